/**
 * The lab at a glance: instruments past or near their calibration due date (a run refuses
 * an overdue one), the latest runs, and how many of each there are.
 */
import { useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { formatUtc } from "../format/quantity";
import { describeDue, DUE_SOON_DAYS, type Instrument, instrumentLabel } from "../instruments/calibration";
import { instrumentListQuery } from "../instruments/queries";
import { coilSystemListQuery } from "../lab/queries";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { procedureName } from "../runs/procedures";
import { runListQuery } from "../runs/queries";
import { StateBadge } from "../runs/StateBadge";

const WARNINGS = 100;
const RECENT_RUNS = 10;

const byDueDate = (items: readonly Instrument[]) =>
  [...items].sort((a, b) => (a.days_until_due ?? 0) - (b.days_until_due ?? 0) || a.id - b.id);

export function DashboardPage() {
  const overdue = useQuery(instrumentListQuery({ calibration_state: "overdue" }, WARNINGS, 0));
  const dueSoon = useQuery(instrumentListQuery({ calibration_state: "due_soon" }, WARNINGS, 0));
  const instruments = useQuery(instrumentListQuery({}, 1, 0));
  const coilSystems = useQuery(coilSystemListQuery(1, 0));
  const runs = useQuery(runListQuery(RECENT_RUNS, 0));

  return (
    <>
      <h1>Dashboard</h1>
      <ul className="counts" aria-label="Counts">
        <Count label="Instruments" value={instruments.data?.total} to="/instruments" />
        <Count label="Overdue" value={overdue.data?.total} to="/instruments?calibration_state=overdue" />
        <Count label={`Due within ${DUE_SOON_DAYS} days`} value={dueSoon.data?.total}
               to="/instruments?calibration_state=due_soon" />
        <Count label="Coil systems" value={coilSystems.data?.total} to="/coil-systems" />
        <Count label="Runs" value={runs.data?.total} to="/runs" />
      </ul>

      <section aria-labelledby="due-heading">
        <h2 id="due-heading">Calibration due</h2>
        {(overdue.isPending || dueSoon.isPending) && <Loading what="the calibration due dates" />}
        <ErrorMessage error={overdue.error ?? dueSoon.error} title="Could not load the due dates" />
        {overdue.data && overdue.data.total > 0 && (
          <div role="alert" className="alert" aria-labelledby="overdue-heading">
            <h3 id="overdue-heading">
              Overdue: {overdue.data.total} {overdue.data.total === 1 ? "instrument" : "instruments"}
            </h3>
            <p>A run refuses an instrument past its calibration due date: send it for calibration.</p>
            <DueList items={byDueDate(overdue.data.items)} total={overdue.data.total} state="overdue" />
          </div>
        )}
        {dueSoon.data && dueSoon.data.total > 0 && (
          <section className="warning" aria-labelledby="due-soon-heading">
            <h3 id="due-soon-heading">
              Due within {DUE_SOON_DAYS} days: {dueSoon.data.total} {dueSoon.data.total === 1 ? "instrument" : "instruments"}
            </h3>
            <DueList items={byDueDate(dueSoon.data.items)} total={dueSoon.data.total} state="due_soon" />
          </section>
        )}
        {overdue.data?.total === 0 && dueSoon.data?.total === 0 && (
          <p>No instrument is overdue or due within {DUE_SOON_DAYS} days.</p>
        )}
      </section>

      <section aria-labelledby="recent-runs-heading">
        <h2 id="recent-runs-heading">Recent runs</h2>
        {runs.isPending && <Loading what="runs" />}
        <ErrorMessage error={runs.error} title="Could not load the runs" />
        {runs.data && runs.data.items.length === 0 && (
          <p>
            No runs yet. Start one from a <Link to="/coil-systems">coil system</Link>.
          </p>
        )}
        {runs.data && runs.data.items.length > 0 && (
          <table aria-labelledby="recent-runs-heading">
            <thead>
              <tr>
                <th scope="col">Run</th>
                <th scope="col">State</th>
                <th scope="col">Procedure</th>
                <th scope="col">Operator</th>
                <th scope="col">Created (UTC)</th>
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
                  <td>{run.operator_email}</td>
                  <td className="nowrap">{formatUtc(run.created_at)}</td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
        {runs.data && runs.data.total > RECENT_RUNS && (
          <p>
            <Link to="/runs">All {runs.data.total} runs</Link>
          </p>
        )}
      </section>
    </>
  );
}

function Count({ label, value, to }: { label: string; value: number | undefined; to: string }) {
  return (
    <li>
      <strong>{value ?? "…"}</strong> <Link to={to}>{label}</Link>
    </li>
  );
}

function DueList(props: { items: Instrument[]; total: number; state: "overdue" | "due_soon" }) {
  return (
    <>
      <ul>
        {props.items.map((instrument) => (
          <li key={instrument.id}>
            <Link to={`/instruments/${instrument.id}`}>{instrumentLabel(instrument)}</Link>
            {" — due "}
            {instrument.calibration_due}
            {instrument.days_until_due !== null && instrument.days_until_due !== undefined && (
              <> ({describeDue(instrument.days_until_due)})</>
            )}
          </li>
        ))}
      </ul>
      {props.total > props.items.length && (
        <p>
          <Link to={`/instruments?calibration_state=${props.state}`}>All {props.total}</Link>
        </p>
      )}
    </>
  );
}
