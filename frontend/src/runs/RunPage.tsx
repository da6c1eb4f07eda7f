import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { Fragment, useEffect, useRef } from "react";
import { Link, useParams } from "react-router-dom";

import type { Schemas } from "../api/client";
import { RunBudgetPanel } from "../budgets/RunBudgetPanel";
import { CertificatePanel } from "../certificates/CertificatePanel";
import { formatDuration, formatPlain, formatResult, formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ReviewPanel } from "../reviews/ReviewPanel";
import { RunInstruments } from "./RunInstruments";
import { hasReview } from "../reviews/visibility";
import { AuditorView } from "./AuditorView";
import { CovarianceTables } from "./CovarianceTable";
import { MonteCarloPlot } from "./MonteCarloPlot";
import { ProgressBar } from "./ProgressBar";
import type { RunEvent, RunLive } from "./liveStream";
import {
  abortRunMutation,
  pauseRunMutation,
  resumeRunMutation,
  runEventsQuery,
  runKeys,
  runQuery,
  runSamplesQuery,
} from "./queries";
import { parameterFacts, solvedQuantity } from "./procedures";
import { RepetitionPlots } from "./RepetitionPlot";
import { ResultDetailsTable } from "./ResultDetailsTable";
import { canIssueCertificate, isBroken, isSettled } from "./states";
import { StateBadge } from "./StateBadge";
import { TimeRecordPlot } from "./TimeRecordPlot";
import { emptyTimeRecord } from "./timeRecord";
import { useRunLive } from "./useRunLive";

type Run = Schemas["RunRead"];

const WAITING: Partial<Record<Run["state"], string>> = {
  queued: "Waiting for the station worker to start the sequence…",
  running: "Acquiring: the coil currents are being switched and the field recorded.",
  paused: "Paused by the operator: the coils are de-energised. Resume records the interrupted repetition again.",
  acquired: "Acquisition finished; waiting for a solver…",
};

export function RunPage() {
  const id = Number(useParams().runId);
  const queryClient = useQueryClient();
  const run = useQuery(runQuery(id));
  const live = run.data !== undefined && !isSettled(run.data.state);
  const axes = run.data?.axes ?? [];
  const samples = useQuery({ ...runSamplesQuery(queryClient, id, axes), enabled: run.data !== undefined });
  const stream = useRunLive(id, live, samples.isSuccess, axes);
  const pastEvents = useQuery({ ...runEventsQuery(id), enabled: run.data !== undefined && !live });
  const events = live ? stream.events : (pastEvents.data ?? []);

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
        Run {data.id}: {runTitle(data)}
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
          {waitingText(data) && <span className="muted">{waitingText(data)}</span>}
        </p>
        <ProgressBar value={data.progress} label="Run progress" />
        {live && stream.live && <LiveStep live={stream.live} />}
        <div className="actions">
          <PauseResumeButton run={data} />
          <AbortButton run={data} />
        </div>
        <RunFacts run={data} />
      </section>

      <RunInstruments instruments={data.instruments} />

      <EventLog events={events} />

      <ErrorMessage error={samples.error} title="Could not load the time record" />
      <TimeRecordPlot runId={data.id} record={samples.data ?? emptyTimeRecord} />

      {data.result && (
        <section aria-labelledby="result-heading" className="card">
          <h2 id="result-heading">Result</h2>
          <p className="result">{formatResult(data.result)}</p>
          <ResultNotes result={data.result} />
          <ResultDetailsTable result={data.result} />
          <RepetitionPlots result={data.result} />
          <MonteCarloPlot result={data.result} />
          <CovarianceTables result={data.result} />
        </section>
      )}

      <RunBudgetPanel runId={data.id} state={data.state} result={data.result ?? null} />

      {data.result && hasReview(data.state) && <ReviewPanel run={data} />}

      {data.result && canIssueCertificate(data.state) && <CertificatePanel run={data} />}

      <AuditorView runId={data.id} state={data.state} />
    </>
  );
}

/** What the state means while the run is on its way; "Solving for the coil constant…". */
function waitingText(run: Run): string | undefined {
  return run.state === "solving" ? `Solving for ${solvedQuantity[run.procedure]}…` : WAITING[run.state];
}

function RunFacts({ run }: { run: Run }) {
  return (
    <dl className="facts">
      {parameterFacts(run.procedure, run.parameters).map(([label, value]) => (
        <Fragment key={label}>
          <dt>{label}</dt>
          <dd>{value}</dd>
        </Fragment>
      ))}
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

const PROCEDURES: Record<Run["procedure"], string> = {
  coil_constant: "coil constant",
  orthogonality: "orthogonality",
  magnetometer: "magnetometer calibration",
  ambient_survey: "ambient survey",
};

/** "coil constant, axis X", "orthogonality, axes X and Y". */
export function runTitle(run: Pick<Run, "procedure" | "axes">): string {
  const axes = run.axes;
  const where = axes.length === 1 ? `, axis ${axes[0]}` : axes.length === 2 ? `, axes ${axes.join(" and ")}` : "";
  return `${PROCEDURES[run.procedure]}${where}`;
}

/** "+I (0.95 A)" on one axis, "X +0.96 A, Y −1.2 A" on several, "zero" when all are 0 A. */
function describeCurrents(step: NonNullable<RunLive["step"]>): string {
  const currents = Object.entries(step.currents ?? {});
  const signed = (value: number) => `${value > 0 ? "+" : value < 0 ? "−" : ""}${formatPlain(Math.abs(value), 4)} A`;
  if (currents.every(([, value]) => value === 0)) return "zero";
  if (currents.length === 1) {
    const value = currents[0]?.[1] ?? 0;
    return `${value > 0 ? "+I" : "−I"} (${formatPlain(value, 4)} A)`;
  }
  return currents.map(([axis, value]) => `${axis} ${signed(value)}`).join(", ");
}

/** "Repetition 4 of 20, step +I (0.95 A), recording. About 12 s left." */
function LiveStep({ live }: { live: RunLive }) {
  const step = live.step;
  return (
    <p aria-label="Current step">
      {step ? (
        <>
          Repetition {Math.min(step.repetition + 1, live.repetitions)} of {live.repetitions}, step{" "}
          {describeCurrents(step)}, {step.status}.{" "}
        </>
      ) : (
        <>Starting. </>
      )}
      <span className="muted">
        {live.eta_s !== null && live.eta_s !== undefined
          ? `About ${formatDuration(live.eta_s)} left`
          : `${formatDuration(live.remaining_station_s)} of station time left`}
        .
      </span>
    </p>
  );
}

/** Interlocks, pauses, resumes and lost workers as they happen (role log: read aloud politely). */
function EventLog({ events }: { events: RunEvent[] }) {
  if (events.length === 0) return null;
  return (
    <section aria-labelledby="events-heading" className="card">
      <h2 id="events-heading">Acquisition events</h2>
      <ul role="log" aria-label="Acquisition events">
        {events.map((e) => (
          <li key={e.id}>
            <span className="muted">{formatUtc(e.time)}</span> — {e.message}
          </li>
        ))}
      </ul>
    </section>
  );
}

function PauseResumeButton({ run }: { run: Run }) {
  const queryClient = useQueryClient();
  const onSuccess = (updated: Run) => queryClient.setQueryData(runKeys.detail(run.id), updated);
  const pause = useMutation({ ...pauseRunMutation(), onSuccess });
  const resume = useMutation({ ...resumeRunMutation(), onSuccess });
  const waiting = pause.isPending || resume.isPending;
  if (run.state === "paused" || (run.state === "running" && run.pause_requested_at)) {
    return (
      <>
        <ErrorMessage error={resume.error} title="The run was not resumed" />
        {run.state === "running" && <p className="muted">Pause requested; de-energising…</p>}
        <button type="button" onClick={() => resume.mutate(run.id)} disabled={waiting}>
          Resume run
        </button>
      </>
    );
  }
  if (run.state !== "running") return null;
  return (
    <>
      <ErrorMessage error={pause.error} title="The run was not paused" />
      <button type="button" className="secondary" onClick={() => pause.mutate(run.id)} disabled={waiting}>
        Pause run
      </button>
    </>
  );
}

function AbortButton({ run }: { run: Run }) {
  const queryClient = useQueryClient();
  const abort = useMutation({
    ...abortRunMutation(),
    onSuccess: (updated) => queryClient.setQueryData(runKeys.detail(run.id), updated),
  });
  if (!["queued", "running", "paused"].includes(run.state)) return null;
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
