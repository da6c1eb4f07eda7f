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
