/**
 * The audit trail, for auditors: who did what and when, filtered by record, person, action
 * and UTC time, a page at a time, and the same selection as CSV. The filters live in the
 * URL, so a record's page can link to its history.
 */
import { keepPreviousData, queryOptions, useMutation, useQuery } from "@tanstack/react-query";
import { type FormEvent, useEffect, useState } from "react";
import { Link, useSearchParams } from "react-router-dom";

import { api } from "../api/client";
import { fieldMessages, messageFor, unwrap } from "../api/errors";
import { saveBlob } from "../certificates/download";
import { formatUtc } from "../format/quantity";
import { plainMessage } from "../instruments/formErrors";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError, invalidProps } from "../layout/FormFields";
import { ListControls } from "../layout/ListControls";
import {
  type AuditFilterForm,
  type AuditQuery,
  auditQuery,
  changesOf,
  emptyAuditFilters,
  formatValue,
  queryToForm,
  queryToSearch,
  searchToQuery,
} from "./filters";

const PAGE = 50;

/** The tables whose records are audited (the server names them all in its 422 otherwise). */
const ENTITIES = [
  "instruments",
  "instrument_certificates",
  "coil_systems",
  "coil_axes",
  "coil_parameter_sets",
  "sites",
  "site_surveys",
  "runs",
  "results",
  "certificates",
  "budget_templates",
  "run_budgets",
  "users",
  "api_tokens",
];

const ACTIONS = ["create", "update", "state", "certificate_received", "issue", "revoke", "import",
  "abort_requested", "pause_requested", "resume_requested"];

const auditListQuery = (query: AuditQuery, limit: number, offset: number) =>
  queryOptions({
    queryKey: ["audit", "list", { ...query, limit, offset }],
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/audit", { params: { query: { ...query, limit, offset } }, signal })),
  });

/** The CSV of the same filters, fetched with the bearer token (a plain link could not send it). */
async function downloadAuditCsv(query: AuditQuery): Promise<void> {
  const blob = unwrap(
    await api.GET("/api/v1/audit.csv", { params: { query }, parseAs: "blob" }),
  ) as Blob;
  saveBlob(blob, "audit.csv");
}

export function AuditPage() {
  const [params, setParams] = useSearchParams();
  const query = searchToQuery(params);
  const offset = Math.max(0, Number(params.get("offset")) || 0);
  const [form, setForm] = useState<AuditFilterForm>(() => queryToForm(query));
  const search = params.toString();
  // the URL changed from outside (a link, back/forward): show its filters
  useEffect(() => setForm(queryToForm(searchToQuery(new URLSearchParams(search)))), [search]);

  const events = useQuery({ ...auditListQuery(query, PAGE, offset), placeholderData: keepPreviousData });
  const download = useMutation({ mutationFn: downloadAuditCsv });
  const messages = fieldMessages(events.error);
  const set = (patch: Partial<AuditFilterForm>) => setForm((old) => ({ ...old, ...patch }));

  function apply(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setParams(queryToSearch(auditQuery(form)));
  }

  function clear() {
    setForm(emptyAuditFilters);
    setParams(new URLSearchParams());
  }

  function goTo(next: number) {
    const p = queryToSearch(query);
    if (next > 0) p.set("offset", String(next));
    setParams(p);
  }

  const error = (field: string) => plainMessage(messageFor(messages, field));

  return (
    <>
      <h1>Audit trail</h1>
      <p className="muted">
        Every change to the lab's records: who, when (UTC) and what changed. Events are never
        changed or deleted.
      </p>
      <form onSubmit={apply} noValidate className="form toolbar" role="search" aria-label="Filter the audit trail">
        <div className="toolbar-field">
          <label htmlFor="audit-entity">Record type</label>
          <select id="audit-entity" value={form.entity} onChange={(e) => set({ entity: e.target.value })}
                  {...invalidProps("audit-entity", error("entity"))}>
            <option value="">Any</option>
            {ENTITIES.map((name) => <option key={name} value={name}>{name}</option>)}
          </select>
          <FieldError id="audit-entity" message={error("entity")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="audit-entity-id">Record id</label>
          <input id="audit-entity-id" type="number" inputMode="numeric" className="short" value={form.entityId}
                 onChange={(e) => set({ entityId: e.target.value })}
                 {...invalidProps("audit-entity-id", error("entity_id"))} />
          <FieldError id="audit-entity-id" message={error("entity_id")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="audit-actor">Who</label>
          <input id="audit-actor" type="text" value={form.actor} placeholder="email, user id or system"
                 onChange={(e) => set({ actor: e.target.value })} {...invalidProps("audit-actor", error("actor"))} />
          <FieldError id="audit-actor" message={error("actor")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="audit-action">Action</label>
          <input id="audit-action" type="text" list="audit-actions" value={form.action}
                 onChange={(e) => set({ action: e.target.value })} {...invalidProps("audit-action", error("action"))} />
          <datalist id="audit-actions">
            {ACTIONS.map((a) => <option key={a} value={a} />)}
          </datalist>
          <FieldError id="audit-action" message={error("action")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="audit-from">From (UTC)</label>
          <input id="audit-from" type="datetime-local" step={1} value={form.from}
                 onChange={(e) => set({ from: e.target.value })} {...invalidProps("audit-from", error("from"))} />
          <FieldError id="audit-from" message={error("from")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="audit-to">To (UTC, before)</label>
          <input id="audit-to" type="datetime-local" step={1} value={form.to}
                 onChange={(e) => set({ to: e.target.value })} {...invalidProps("audit-to", error("to"))} />
          <FieldError id="audit-to" message={error("to")} />
        </div>
        <div className="actions">
          <button type="submit">Apply filters</button>
          <button type="button" className="secondary" onClick={clear}>
            Clear
          </button>
          <button type="button" className="secondary" disabled={download.isPending}
                  onClick={() => download.mutate(query)}>
            {download.isPending ? "Downloading…" : "Download CSV"}
          </button>
        </div>
      </form>
      <p className="hint">Times are UTC. The CSV holds every event matching the filters in force, oldest first.</p>
      <ErrorMessage error={download.error} title="The CSV could not be downloaded" />
      {events.isPending && <Loading what="the audit trail" />}
      <ErrorMessage error={events.error} title="Could not load the audit trail" />
      {events.data && events.data.items.length === 0 && <p>No event matches these filters.</p>}
      {events.data && events.data.items.length > 0 && (
        <table className="audit">
          <caption className="visually-hidden">Audit events, newest first</caption>
          <thead>
            <tr>
              <th scope="col" className="when">When (UTC)</th>
              <th scope="col" className="who">Who</th>
              <th scope="col" className="action">Action</th>
              <th scope="col" className="record">Record</th>
              <th scope="col">Changes (before → after)</th>
            </tr>
          </thead>
          <tbody>
            {events.data.items.map((event) => (
              <tr key={event.id}>
                <td>{formatUtc(event.at)}</td>
                <td>{event.actor_email ?? <span className="muted">system</span>}</td>
                <td>{event.action}</td>
                <td>
                  <RecordName entity={event.entity} id={event.entity_id} />
                </td>
                <td className="changes-cell">
                  <Changes changes={event.changes} />
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {events.data && <ListControls total={events.data.total} limit={PAGE} offset={offset} onOffset={goTo} />}
    </>
  );
}

/** The pages of the records that have one. */
const RECORD_PAGES: Record<string, string> = {
  instruments: "/instruments",
  coil_systems: "/coil-systems",
  runs: "/runs",
  sites: "/sites",
};

function RecordName({ entity, id }: { entity: string; id: number }) {
  const page = RECORD_PAGES[entity];
  const name = `${entity} #${id}`;
  return page ? <Link to={`${page}/${id}`}>{name}</Link> : <>{name}</>;
}

function Changes({ changes }: { changes: Record<string, unknown> }) {
  const list = changesOf(changes);
  if (list.length === 0) return <span className="muted">—</span>;
  return (
    <ul className="changes">
      {list.map((c) => (
        <li key={c.field}>
          <code>{c.field}</code>:{" "}
          {c.update ? (
            <>
              {formatValue(c.before)} → {formatValue(c.after)}
            </>
          ) : (
            formatValue(c.after)
          )}
        </li>
      ))}
    </ul>
  );
}
