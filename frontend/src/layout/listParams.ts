/**
 * A list page's search, filters and page live in the URL (?q=…&kind=…&offset=…), so that a
 * filtered list can be linked to and the browser's Back returns to it. Any filter change
 * goes back to the first page; typing a search replaces the history entry instead of adding
 * one per keystroke. Pure: the hook in useListParams.ts applies it to the router.
 */
export function withParam(old: URLSearchParams, key: string, value: string): URLSearchParams {
  const next = new URLSearchParams(old);
  if (value && !(key === "offset" && value === "0")) next.set(key, value);
  else next.delete(key);
  if (key !== "offset") next.delete("offset");
  return next;
}

/** The page's offset in the URL: a whole number ≥ 0, else 0. */
export function offsetOf(params: URLSearchParams): number {
  return Math.max(0, Math.floor(Number(params.get("offset"))) || 0);
}

/** The value of ``key`` when it is one of ``allowed``, else "" (no filter). */
export function oneOf<T extends string>(value: string | null, allowed: readonly T[]): T | "" {
  return value !== null && (allowed as readonly string[]).includes(value) ? (value as T) : "";
}
