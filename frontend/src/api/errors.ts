/**
 * The API's one error shape is `{"detail": string, "errors"?: [...]}`; `detail` is written
 * for people, so it is what the UI shows.
 */

export interface ApiErrorBody {
  detail: string;
  errors?: unknown[];
}

export class ApiError extends Error {
  override readonly name = "ApiError";

  constructor(
    readonly status: number,
    message: string,
    readonly errors?: unknown[],
  ) {
    super(message);
  }
}

/** The human-readable message of an error body, whatever shape it has. */
export function detailOf(body: unknown, status: number, statusText = ""): string {
  if (body !== null && typeof body === "object" && "detail" in body) {
    const { detail } = body as { detail: unknown };
    if (typeof detail === "string" && detail) return detail;
    // FastAPI's own shape, in case a route bypasses the app's error handlers
    if (Array.isArray(detail)) {
      const messages = detail
        .map((e) => (e && typeof e === "object" && "msg" in e ? String(e.msg) : ""))
        .filter(Boolean);
      if (messages.length) return messages.join("; ");
    }
  }
  if (typeof body === "string" && body.trim()) return body.trim();
  return `The server answered ${status}${statusText ? ` ${statusText}` : ""}`;
}

export function toApiError(response: Response, body: unknown): ApiError {
  const errors =
    body && typeof body === "object" && "errors" in body && Array.isArray(body.errors)
      ? (body.errors as unknown[])
      : undefined;
  return new ApiError(response.status, detailOf(body, response.status, response.statusText), errors);
}

/** The data of an openapi-fetch result, or an ApiError carrying the server's `detail`. */
export function unwrap<T>(result: { data?: T; error?: unknown; response: Response }): T {
  if (!result.response.ok || result.error !== undefined) {
    throw toApiError(result.response, result.error);
  }
  return result.data as T;
}

/** What to tell the user about any error thrown by a query or mutation. */
export function errorMessage(error: unknown): string {
  if (error instanceof ApiError) return error.message;
  if (error instanceof TypeError) return `Could not reach the Gausslab server (${error.message}).`;
  if (error instanceof Error) return error.message;
  return String(error);
}

/** Messages per form field, keyed by the field's path: "current_a", "current_a.0", "interlocks.hold_s". */
export type FieldMessages = Readonly<Record<string, string>>;

const FIELD_PREFIX = /^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]+)*): (.+)$/s;

/**
 * The messages of an error that belong to particular fields, for showing next to them.
 * A validation error's `errors` give each message's location (`loc`: "body", then for a
 * union its tag, listed in `tags`, then the field); the app's own 422s name the field at the
 * start of `detail` ("current_a: 5.0 A is above …"). Messages that name no field are left to
 * the form's alert, which shows the whole `detail` anyway.
 */
export function fieldMessages(error: unknown, tags: readonly string[] = []): FieldMessages {
  if (!(error instanceof ApiError) || error.status !== 422) return {};
  const out: Record<string, string[]> = {};
  const add = (key: string, message: string) => (out[key] ??= []).push(message);
  const fromText = (text: string): boolean => {
    const match = FIELD_PREFIX.exec(text.replace(/^Value error, /, ""));
    if (!match) return false;
    add(match[1]!, match[2]!);
    return true;
  };
  if (error.errors && error.errors.length > 0) {
    for (const entry of error.errors) {
      if (!entry || typeof entry !== "object") continue;
      const { loc, msg } = entry as { loc?: unknown; msg?: unknown };
      if (typeof msg !== "string") continue;
      const path = (Array.isArray(loc) ? loc : []).map(String);
      if (["body", "query", "path"].includes(path[0] ?? "")) path.shift();
      if (path.length > 0 && tags.includes(path[0]!)) path.shift();
      if (path.length > 0) add(path.join("."), msg);
      else fromText(msg); // a check across fields: "Value error, axes: two different axes …"
    }
  } else {
    fromText(error.message);
  }
  return Object.fromEntries(Object.entries(out).map(([key, messages]) => [key, unique(messages).join("; ")]));
}

/** The messages for `key` and the fields under it ("current_a" takes "current_a.1"), or undefined. */
export function messageFor(messages: FieldMessages, key: string): string | undefined {
  const found = Object.entries(messages)
    .filter(([k]) => k === key || k.startsWith(`${key}.`))
    .map(([, message]) => message);
  return found.length > 0 ? unique(found).join("; ") : undefined;
}

const unique = (messages: readonly string[]): string[] => [...new Set(messages)];
