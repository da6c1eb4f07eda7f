import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { useEffect, useRef } from "react";
import { Link, useParams } from "react-router-dom";

import type { Schemas } from "../api/client";
import { CertificatePanel } from "../certificates/CertificatePanel";
import { formatPlain, formatResult, formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ProgressBar } from "./ProgressBar";
import { abortRunMutation, runKeys, runQuery, runSamplesQuery } from "./queries";
import { RepetitionPlot } from "./RepetitionPlot";
import { canIssueCertificate, isBroken, isSettled } from "./states";
import { StateBadge } from "./StateBadge";
import { TimeRecordPlot } from "./TimeRecordPlot";
import { emptyTimeRecord } from "./timeRecord";

type Run = Schemas["RunRead"];

const WAITING: Partial<Record<Run["state"], string>> = {
  queued: "Waiting for the station worker to start the sequence…",
  running: "Acquiring: the coil currents are being switched and the field recorded.",
  acquired: "Acquisition finished; waiting for a solver…",
  solving: "Solving for the coil constant…",
};

export function RunPage() {
  const id = Number(useParams().runId);
  const queryClient = useQueryClient();
  const run = useQuery(runQuery(id));
  const live = run.data !== undefined && !isSettled(run.data.state);
  const samples = useQuery({ ...runSamplesQuery(queryClient, id, live), enabled: run.data !== undefined });

  // When a run settles while we watch, fetch its time record once more for the last samples.
  const wasLive = useRef(false);
  useEffect(() => {
    if (live) wasLive.current = true;
    else if (wasLive.current) {
      wasLive.current = false;
      void queryClient.invalidateQueries({ queryKey: runKeys.samples(id), exact: true });
    }
  }, [live, id, queryClient]);

  if (run.isPending) return <Loading what={`run ${id}`} />;
  if (run.error) return <ErrorMessage error={run.error} title={`Could not load run ${id}`} />;
  const data = run.data;

  return (
    <>
      <p className="breadcrumb">
        <Link to="/runs">Runs</Link> / <Link to={`/coil-systems/${data.coil_system_id}`}>coil system</Link>
      </p>
      <h1>
        Run {data.id}: coil constant, axis {data.axis_name}
      </h1>

      {isBroken(data.state) && (
        <div role="alert" className="alert big">
          <strong>Run {data.state}.</strong> {data.error ?? "No reason was recorded."}
          <br />
          <span className="muted">The data recorded so far is kept and shown below.</span>
        </div>
      )}

      <section aria-labelledby="status-heading" className="card">
        <h2 id="status-heading">Status</h2>
        <p role="status">
          State: <StateBadge state={data.state} />{" "}
          {WAITING[data.state] && <span className="muted">{WAITING[data.state]}</span>}
        </p>
        <ProgressBar value={data.progress} label="Run progress" />
        <AbortButton run={data} />
        <RunFacts run={data} />
      </section>

      <ErrorMessage error={samples.error} title="Could not load the time record" />
      <TimeRecordPlot runId={data.id} record={samples.data ?? emptyTimeRecord} />

      {data.result && (
        <section aria-labelledby="result-heading" className="card">
          <h2 id="result-heading">Result</h2>
          <p className="result">{formatResult(data.result)}</p>
          <ResultNotes result={data.result} />
          <RepetitionPlot result={data.result} />
        </section>
      )}

      {data.result && canIssueCertificate(data.state) && <CertificatePanel run={data} />}
    </>
  );
}

function RunFacts({ run }: { run: Run }) {
  const p = run.parameters;
  const num = (key: string, unit: string, prefix = "") =>
    typeof p[key] === "number" ? `${prefix}${formatPlain(p[key], 4)} ${unit}` : "—";
  return (
    <dl className="facts">
      <dt>Current</dt>
      <dd>{num("current_a", "A", "±")}</dd>
      <dt>Repetitions</dt>
      <dd>{typeof p["repetitions"] === "number" ? p["repetitions"] : "—"}</dd>
      <dt>Dwell per step</dt>
      <dd>{num("dwell_s", "s")}</dd>
      <dt>Dead band</dt>
      <dd>{num("dead_band_s", "s")}</dd>
      <dt>Station</dt>
      <dd>{run.station}</dd>
      <dt>Operator</dt>
      <dd>{run.operator_email}</dd>
      <dt>Created</dt>
      <dd>{formatUtc(run.created_at)}</dd>
      {/* the station's clock: accelerated in the virtual lab, so it runs ahead of "Created" */}
      <dt>Started (station clock)</dt>
      <dd>{formatUtc(run.started_at)}</dd>
      <dt>Finished (station clock)</dt>
      <dd>{formatUtc(run.finished_at)}</dd>
    </dl>
  );
}

function ResultNotes({ result }: { result: NonNullable<Run["result"]> }) {
  const d = result.details;
  const excluded = Array.isArray(d["excluded"]) ? (d["excluded"] as [number, string][]) : [];
  const sd = typeof d["std_dev_nt_per_a"] === "number" ? d["std_dev_nt_per_a"] : null;
  const method = typeof d["method"] === "string" ? d["method"] : null;
  const coverage = typeof d["coverage"] === "string" ? d["coverage"] : null;
  return (
    <>
      <p className="muted">
        {sd !== null && <>Standard deviation of the repetitions s = {sd.toFixed(3)} nT/A. </>}
        {method && <>Method: {method}. </>}
        {coverage && <>Coverage: {coverage}. </>}
        Solved {formatUtc(result.created_at)}, software {result.software_version}.
      </p>
      {excluded.length > 0 && (
        <>
          <h3>Excluded repetitions</h3>
          <ul>
            {excluded.map(([rep, why]) => (
              <li key={rep}>
                Repetition {rep}: {why}
              </li>
            ))}
          </ul>
        </>
      )}
    </>
  );
}

function AbortButton({ run }: { run: Run }) {
  const queryClient = useQueryClient();
  const abort = useMutation({
    ...abortRunMutation(),
    onSuccess: (updated) => queryClient.setQueryData(runKeys.detail(run.id), updated),
  });
  if (!["queued", "running"].includes(run.state)) return null;
  if (run.abort_requested_at) return <p className="muted">Abort requested; stopping…</p>;
  return (
    <>
      <ErrorMessage error={abort.error} title="The run was not aborted" />
      <button type="button" className="secondary" onClick={() => abort.mutate(run.id)}
              disabled={abort.isPending}>
        Abort run
      </button>
    </>
  );
}
