/**
 * The coil system's calibrated parameters: the version in force (constants and angles with u
 * and U), every version (who approved it, when, from which runs), the drift of each parameter
 * across versions with its ±2u band, and — for reviewers — a new version from solved runs.
 *
 * Load problems are said in plain text, not as alerts: the page's alert is the start form's.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, Fragment, useId, useMemo, useState } from "react";
import { Link } from "react-router-dom";

import { errorMessage, fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canReview } from "../auth/roles";
import { formatPlain, formatUtc } from "../format/quantity";
import { SaveError } from "../layout/SaveError";
import { TextField } from "../layout/TextField";
import { Plot, type PlotLayout } from "../plot/Plot";
import {
  COVERAGE,
  driftSeries,
  driftTraces,
  estimateIn,
  type Parameter,
  parametersOf,
  type ParameterSetLike,
} from "./parameters";
import { type CoilSystem, coilSystemKeys, parameterSetsFromRunsMutation, parameterSetsQuery } from "./queries";

export function ParameterSetsPanel({ system }: { system: CoilSystem }) {
  const sets = useQuery(parameterSetsQuery(system.id));
  const me = useQuery(meQuery());
  const items = (sets.data?.items ?? []) as ParameterSetLike[];
  const current = (system.current_parameters ?? null) as ParameterSetLike | null;

  return (
    <>
      <section aria-labelledby="parameters-heading" className="card">
        <h2 id="parameters-heading">Parameters in force</h2>
        {current ? <InForce set={current} /> : <p>No calibrated parameters yet: the approximate constants above apply.</p>}
      </section>
      <section aria-labelledby="parameter-versions-heading" className="card">
        <h2 id="parameter-versions-heading">Parameter versions</h2>
        {sets.isPending && <p className="muted">Loading the parameter versions…</p>}
        {sets.error && <p className="muted">The parameter versions could not be loaded: {errorMessage(sets.error)}</p>}
        {sets.data && items.length === 0 && <p className="muted">No versions yet.</p>}
        {items.length > 0 && <VersionTable sets={items} />}
        {items.length > 0 && <DriftCharts sets={items} />}
        {canReview(me.data?.role) && <FromRunsForm systemId={system.id} />}
      </section>
    </>
  );
}

function InForce({ set }: { set: ParameterSetLike }) {
  const parameters = parametersOf([set]);
  return (
    <>
      <p className="muted">
        Version {set.version}, approved {formatUtc(set.approved_at)}
        {set.approved_by_email && <> by {set.approved_by_email}</>}.
      </p>
      <table className="details-table">
        <thead>
          <tr>
            <th scope="col">Parameter</th>
            <th scope="col" className="num">Value</th>
            <th scope="col" className="num">u</th>
            <th scope="col" className="num">U (k={COVERAGE})</th>
          </tr>
        </thead>
        <tbody>
          {parameters.map((p) => {
            const e = estimateIn(set, p)!;
            return (
              <tr key={p.id}>
                <th scope="row">{p.label}</th>
                <td className="num">{formatPlain(e.value, p.decimals)} {p.unit}</td>
                <td className="num">{formatPlain(e.standard_uncertainty, p.decimals + 1)} {p.unit}</td>
                <td className="num">{formatPlain(COVERAGE * e.standard_uncertainty, p.decimals + 1)} {p.unit}</td>
              </tr>
            );
          })}
        </tbody>
      </table>
    </>
  );
}

function VersionTable({ sets }: { sets: ParameterSetLike[] }) {
  const parameters = parametersOf(sets);
  const newestFirst = [...sets].sort((a, b) => b.version - a.version);
  return (
    <table>
      <caption className="visually-hidden">Parameter versions, newest first</caption>
      <thead>
        <tr>
          <th scope="col">Version</th>
          {parameters.map((p) => (
            <th key={p.id} scope="col" className="num">
              {p.name} ({p.unit})
            </th>
          ))}
          <th scope="col">Approved by</th>
          <th scope="col">Approved (UTC)</th>
          <th scope="col">Source runs</th>
          <th scope="col">Note</th>
        </tr>
      </thead>
      <tbody>
        {newestFirst.map((set) => (
          <tr key={set.id}>
            <th scope="row">{set.version}</th>
            {parameters.map((p) => {
              const e = estimateIn(set, p);
              return (
                <td key={p.id} className="num nowrap">
                  {e ? formatPlain(e.value, p.decimals) : "—"}
                  {e && <span className="muted"> ± {formatPlain(e.standard_uncertainty, p.decimals + 1)}</span>}
                </td>
              );
            })}
            <td>{set.approved_by_email ?? "—"}</td>
            <td className="nowrap">{formatUtc(set.approved_at)}</td>
            <td>
              {set.source_run_ids.length === 0
                ? "—"
                : set.source_run_ids.map((runId, i) => (
                    <Fragment key={runId}>
                      {i > 0 && ", "}
                      <Link to={`/runs/${runId}`}>run {runId}</Link>
                    </Fragment>
                  ))}
            </td>
            <td>{set.note}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}

/** One small chart per parameter chosen (the coil constants to begin with). */
function DriftCharts({ sets }: { sets: ParameterSetLike[] }) {
  const parameters = useMemo(() => parametersOf(sets), [sets]);
  const [chosen, setChosen] = useState<ReadonlySet<string> | null>(null);
  const shown = chosen ?? new Set(parameters.filter((p) => p.group === "constants").map((p) => p.id));
  const toggle = (id: string) => {
    const next = new Set(shown);
    if (next.has(id)) next.delete(id);
    else next.add(id);
    setChosen(next);
  };
  return (
    <>
      <h3>Drift across versions</h3>
      <fieldset className="choices inline">
        <legend className="visually-hidden">Parameters to chart</legend>
        {parameters.map((p) => (
          <label key={p.id}>
            <input type="checkbox" checked={shown.has(p.id)} onChange={() => toggle(p.id)} /> {p.label}
          </label>
        ))}
      </fieldset>
      <div className="chart-grid">
        {parameters
          .filter((p) => shown.has(p.id))
          .map((p) => (
            <DriftChart key={p.id} sets={sets} parameter={p} />
          ))}
      </div>
    </>
  );
}

function DriftChart({ sets, parameter }: { sets: ParameterSetLike[]; parameter: Parameter }) {
  const headingId = useId();
  const series = useMemo(() => driftSeries(sets, parameter), [sets, parameter]);
  const data = useMemo(() => driftTraces(series), [series]);
  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 90, r: 16, t: 8, b: 44 },
      showlegend: false,
      xaxis: { title: { text: "Version" }, dtick: 1, zeroline: false },
      yaxis: { title: { text: `${parameter.unit}` }, exponentformat: "none", tickformat: parameter.group === "constants" ? ".2f" : ".4f" },
    }),
    [parameter],
  );
  return (
    <figure className="figure small" aria-labelledby={headingId}>
      <h4 id={headingId}>{parameter.label}</h4>
      <Plot data={data} layout={layout} height={240}
            label={`${parameter.label} in ${parameter.unit} of each version with its ±${COVERAGE}u band`} />
      <figcaption>
        {series.version.length} version{series.version.length === 1 ? "" : "s"}; the band is ±{COVERAGE}u.
      </figcaption>
    </figure>
  );
}

/** Reviewers: a new version from solved runs of this system (the rest carried forward). */
function FromRunsForm({ systemId }: { systemId: number }) {
  const queryClient = useQueryClient();
  const [runs, setRuns] = useState("");
  const [note, setNote] = useState("");
  const approve = useMutation({
    ...parameterSetsFromRunsMutation(systemId),
    onSuccess: () => {
      setRuns("");
      setNote("");
      void queryClient.invalidateQueries({ queryKey: coilSystemKeys.detail(systemId) });
    },
  });
  const messages = fieldMessages(approve.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    const ids = runs
      .split(/[\s,;]+/)
      .filter(Boolean)
      .map((t) => (/^\d+$/.test(t) ? Number(t) : t)) as number[];
    approve.mutate({ run_ids: ids, note: note.trim() });
  }

  return (
    <details className="advanced">
      <summary>Approve a new version from solved runs</summary>
      <form onSubmit={submit} noValidate className="form grid">
        <TextField id="parameters-runs" label="Run numbers" value={runs} onChange={setRuns}
                   error={messageFor(messages, "run_ids")}
                   hint="Solved coil-constant and orthogonality runs of this system, e.g. 12, 14. You may not approve your own runs." />
        <TextField id="parameters-note" label="Approval note" value={note} onChange={setNote}
                   error={messageFor(messages, "note")} />
        <div className="span">
          <SaveError error={approve.error} title="No new version was approved" />
          <button type="submit" disabled={approve.isPending}>
            {approve.isPending ? "Approving…" : "Approve new version"}
          </button>
        </div>
      </form>
    </details>
  );
}
