import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { useState } from "react";
import { Link } from "react-router-dom";

import { formatPlain, formatResultShort, formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { procedureName } from "./procedures";
import { runListQuery } from "./queries";
import { StateBadge } from "./StateBadge";

const PAGE = 50;

export function RunListPage() {
  const [offset, setOffset] = useState(0);
  const runs = useQuery({ ...runListQuery(PAGE, offset), placeholderData: keepPreviousData });

  return (
    <>
      <h1>Runs</h1>
      <p>
        <Link to="/runs/import">Import a time record</Link>{" "}
        <span className="muted">(CSV or IAGA-2002, recorded elsewhere)</span>
      </p>
      {runs.isPending && <Loading what="runs" />}
      <ErrorMessage error={runs.error} title="Could not load the runs" />
      {runs.data && runs.data.items.length === 0 && (
        <p>
          No runs yet. Start one from a <Link to="/coil-systems">coil system</Link>.
        </p>
      )}
      {runs.data && runs.data.items.length > 0 && (
        <table>
          <thead>
            <tr>
              <th scope="col">Run</th>
              <th scope="col">State</th>
              <th scope="col">Procedure</th>
              <th scope="col">Axis</th>
              <th scope="col" className="num">
                Current (A)
              </th>
              <th scope="col">Operator</th>
              <th scope="col">Created (UTC)</th>
              <th scope="col">Result</th>
            </tr>
          </thead>
          <tbody>
            {runs.data.items.map((run) => (
              <tr key={run.id}>
                <td className="nowrap">
                  <Link to={`/runs/${run.id}`}>Run {run.id}</Link>
                </td>
                <td>
                  <StateBadge state={run.state} />
                </td>
                <td>{procedureName[run.procedure]}</td>
                <td>{run.axes.join(", ")}</td>
                <td className="num">{currentsOf(run.parameters["current_a"])}</td>
                <td>{run.operator_email}</td>
                <td className="nowrap">{formatUtc(run.created_at)}</td>
                <td>{run.result ? formatResultShort(run.result) : run.error ? `${run.state}: ${run.error}` : "—"}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {runs.data && runs.data.total > PAGE && (
        <nav aria-label="Pages" className="pager">
          <button
            type="button"
            className="secondary"
            disabled={offset === 0}
            onClick={() => setOffset(Math.max(0, offset - PAGE))}
          >
            Previous page
          </button>
          <span>
            {offset + 1}–{Math.min(offset + PAGE, runs.data.total)} of {runs.data.total}
          </span>
          <button
            type="button"
            className="secondary"
            disabled={offset + PAGE >= runs.data.total}
            onClick={() => setOffset(offset + PAGE)}
          >
            Next page
          </button>
        </nav>
      )}
    </>
  );
}

/** "±0.95" for one axis, "±0.5, ±0.5" for two magnitudes, "—" otherwise. */
function currentsOf(current: unknown): string {
  const values = Array.isArray(current) ? current : [current];
  if (values.length === 0 || !values.every((v) => typeof v === "number")) return "—";
  return values.map((v) => `±${formatPlain(v as number, 4)}`).join(", ");
}
