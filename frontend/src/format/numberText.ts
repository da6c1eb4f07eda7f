/**
 * Numbers typed into forms: "" is "not given"; anything else is sent as a number, or as the
 * text itself when it is not one, so that the server's 422 names the field.
 */

/** undefined for blank text, else the number (or the text, for the server to refuse). */
export function optionalNumber(text: string): number | undefined {
  const trimmed = text.trim();
  if (trimmed === "") return undefined;
  const value = Number(trimmed);
  return (Number.isFinite(value) ? value : trimmed) as number;
}

/** As optionalNumber, but null for blank text: a PATCH that clears a value. */
export function nullableNumber(text: string): number | null {
  return optionalNumber(text) ?? null;
}

/** The text a form shows for a number that may be missing. */
export function numberText(value: number | null | undefined): string {
  return value === null || value === undefined ? "" : String(value);
}
