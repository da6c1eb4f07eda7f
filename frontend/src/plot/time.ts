/**
 * Times for plotly date axes. Plotly shows milliseconds (and Date objects) in the browser's
 * time zone but a date string exactly as written; the axes here say "UTC", so times go in
 * as UTC strings without a zone ("2026-12-13 10:00:00.250").
 */
export function plotlyUtc(ms: number): string {
  return new Date(ms).toISOString().replace("T", " ").replace("Z", "");
}
