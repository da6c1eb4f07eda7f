/**
 * What an auditor looks at on a run: the raw time record as it was recorded (CSV, and the
 * magnetometer record in IAGA-2002), and the run's audit trail — who did what to it, when.
 *
 * Loading and load problems are said in plain text: the run page's status and alert roles
 * belong to the run's state (a refused download is an alert, next to its button).
 */
import { keepPreviousData, queryOptions, useMutation, useQuery } from "@tanstack/react-query";
import { useState } from "react";
import { Link } from "react-router-dom";

import { api } from "../api/client";
import { errorMessage, unwrap } from "../api/errors";
import { changesOf, formatValue } from "../audit/filters";
import { saveBlob } from "../certificates/download";
import { formatUtc } from "../format/quantity";
import { ErrorMessage } from "../layout/ErrorMessage";
import { ListControls } from "../layout/ListControls";

const PAGE = 20;

// The run's state is part of the key: each change of state is an audit event to show.
const runAuditQuery = (runId: number, state: string, offset: number) =>
  queryOptions({
    queryKey: ["audit", "list", { entity: "runs", entity_id: runId, limit: PAGE, offset }, state],
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/audit", {
          params: { query: { entity: "runs", entity_id: runId, limit: PAGE, offset } },
          signal,
        }),
      ),
  });

type RecordFormat = "csv" | "iaga2002";

async function downloadRecord(runId: number, format: RecordFormat): Promise<void> {
  if (format === "csv") {
    const blob = unwrap(
      await api.GET("/api/v1/runs/{run_id}/record.csv", { params: { path: { run_id: runId } }, parseAs: "blob" }),
    ) as Blob;
    saveBlob(blob, `run-${runId}-record.csv`);
  } else {
    const blob = unwrap(
      await api.GET("/api/v1/runs/{run_id}/record.iaga2002", { params: { path: { run_id: runId } }, parseAs: "blob" }),
    ) as Blob;
    saveBlob(blob, `run-${runId}.sec`);
  }
}

export function AuditorView({ runId, state }: { runId: number; state: string }) {
  const [offset, setOffset] = useState(0);
  const events = useQuery({ ...runAuditQuery(runId, state, offset), placeholderData: keepPreviousData });
  const download = useMutation({ mutationFn: (format: RecordFormat) => downloadRecord(runId, format) });

  return (
    <section aria-labelledby="auditor-heading" className="card">
      <h2 id="auditor-heading">Auditor's view</h2>
      <h3>Raw time record</h3>
      <p className="muted">
        Every sample as recorded, with UTC timestamps: as CSV (one column per channel, and the step), or the
        magnetometer record in the INTERMAGNET exchange format IAGA-2002. Both can be imported again.
      </p>
      <div className="actions">
        <button type="button" className="secondary" disabled={download.isPending} onClick={() => download.mutate("csv")}>
          Download time record (CSV)
        </button>
        <button type="button" className="secondary" disabled={download.isPending} onClick={() => download.mutate("iaga2002")}>
          Download time record (IAGA-2002)
        </button>
      </div>
      <ErrorMessage error={download.error} title="The time record could not be downloaded" />

      <h3>Audit trail of the run</h3>
      {events.isPending && <p className="muted">Loading the audit trail…</p>}
      {events.error && <p className="muted">The audit trail could not be loaded: {errorMessage(events.error)}</p>}
      {events.data && events.data.items.length === 0 && <p className="muted">No events.</p>}
      {events.data && events.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Audit events of the run, newest first</caption>
          <thead>
            <tr>
              <th scope="col">When (UTC)</th>
              <th scope="col">Who</th>
              <th scope="col">Action</th>
              <th scope="col">Changes</th>
            </tr>
          </thead>
          <tbody>
            {events.data.items.map((event) => (
              <tr key={event.id}>
                <td className="nowrap">{formatUtc(event.at)}</td>
                <td>{event.actor_email ?? <span className="muted">system</span>}</td>
                <td>{event.action}</td>
                <td>
                  <ul className="changes">
                    {changesOf(event.changes).map((c) => (
                      <li key={c.field}>
                        <code>{c.field}</code>:{" "}
                        {c.update ? `${formatValue(c.before)} → ${formatValue(c.after)}` : formatValue(c.after)}
                      </li>
                    ))}
                  </ul>
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {events.data && <ListControls total={events.data.total} limit={PAGE} offset={offset} onOffset={setOffset} />}
      <p>
        <Link to={`/audit?entity=runs&entity_id=${runId}`}>The run in the audit trail</Link>
      </p>
    </section>
  );
}
