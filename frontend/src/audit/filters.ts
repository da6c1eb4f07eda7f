/**
 * The auditor's filters: the text of the form (UTC times typed in datetime-local inputs),
 * the URL's search parameters that keep them, and the API query (GET /api/v1/audit and
 * /api/v1/audit.csv take the same one).
 */

export interface AuditFilterForm {
  entity: string;
  entityId: string;
  actor: string;
  action: string;
  /** datetime-local text, read as UTC: "2026-03-14T09:26" */
  from: string;
  to: string;
}

export interface AuditQuery {
  entity?: string;
  entity_id?: number;
  actor?: string;
  action?: string;
  from?: string;
  to?: string;
}

export const emptyAuditFilters: AuditFilterForm = { entity: "", entityId: "", actor: "", action: "", from: "", to: "" };

const LOCAL = /^(\d{4}-\d{2}-\d{2})T(\d{2}:\d{2})(:\d{2}(?:\.\d{1,3})?)?$/;

/**
 * A datetime-local value read as UTC, as ISO 8601 with Z: "2026-03-14T09:26" →
 * "2026-03-14T09:26:00Z". Blank → undefined. Text that is no datetime-local value is passed
 * on as typed, for the server to say what is wrong with it.
 */
export function localInputToUtcIso(text: string): string | undefined {
  const trimmed = text.trim();
  if (trimmed === "") return undefined;
  const match = LOCAL.exec(trimmed);
  if (!match) return trimmed;
  return `${match[1]}T${match[2]}${match[3] ?? ":00"}Z`;
}

/** The datetime-local text of a UTC ISO time: "2026-03-14T09:26:00Z" → "2026-03-14T09:26". */
export function utcIsoToLocalInput(iso: string | null | undefined): string {
  if (!iso) return "";
  const ms = Date.parse(iso);
  if (Number.isNaN(ms)) return "";
  const text = new Date(ms).toISOString(); // 2026-03-14T09:26:05.000Z
  return text.endsWith(":00.000Z") ? text.slice(0, 16) : text.slice(0, 19);
}

/** The API query of the form: blanks left out. */
export function auditQuery(form: AuditFilterForm): AuditQuery {
  const query: AuditQuery = {};
  if (form.entity.trim()) query.entity = form.entity.trim();
  if (form.entityId.trim()) query.entity_id = Number(form.entityId.trim());
  if (form.actor.trim()) query.actor = form.actor.trim();
  if (form.action.trim()) query.action = form.action.trim();
  const from = localInputToUtcIso(form.from);
  const to = localInputToUtcIso(form.to);
  if (from) query.from = from;
  if (to) query.to = to;
  return query;
}

const KEYS = ["entity", "entity_id", "actor", "action", "from", "to"] as const;

/** The query kept in the URL (?entity=instruments&entity_id=3&from=…Z). */
export function queryToSearch(query: AuditQuery): URLSearchParams {
  const params = new URLSearchParams();
  for (const key of KEYS) {
    const value = query[key];
    if (value !== undefined && value !== "") params.set(key, String(value));
  }
  return params;
}

export function searchToQuery(params: URLSearchParams): AuditQuery {
  const query: AuditQuery = {};
  for (const key of KEYS) {
    const value = params.get(key);
    if (value === null || value === "") continue;
    if (key === "entity_id") query.entity_id = Number(value);
    else query[key] = value;
  }
  return query;
}

/** The form showing a query (times back in datetime-local text). */
export function queryToForm(query: AuditQuery): AuditFilterForm {
  return {
    entity: query.entity ?? "",
    entityId: query.entity_id !== undefined ? String(query.entity_id) : "",
    actor: query.actor ?? "",
    action: query.action ?? "",
    from: utcIsoToLocalInput(query.from) || (query.from ?? ""),
    to: utcIsoToLocalInput(query.to) || (query.to ?? ""),
  };
}

export interface Change {
  field: string;
  /** undefined for a create (only the value given) */
  before?: unknown;
  after: unknown;
  update: boolean;
}

const isBeforeAfter = (v: unknown): v is { before: unknown; after: unknown } =>
  v !== null && typeof v === "object" && !Array.isArray(v) && Object.keys(v).length === 2 &&
  "before" in v && "after" in v;

/**
 * The changes of an event, field by field: an update stores {"field": {"before", "after"}},
 * a create the values given.
 */
export function changesOf(changes: Record<string, unknown>): Change[] {
  return Object.entries(changes).map(([field, value]) =>
    isBeforeAfter(value)
      ? { field, before: value.before, after: value.after, update: true }
      : { field, after: value, update: false },
  );
}

/** A value as the trail shows it: strings plain, null as "—", anything else as compact JSON. */
export function formatValue(value: unknown): string {
  if (value === null || value === undefined) return "—";
  if (typeof value === "string") return value === "" ? '""' : value;
  return JSON.stringify(value);
}
