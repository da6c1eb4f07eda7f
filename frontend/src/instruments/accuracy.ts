/**
 * An instrument's accuracy specification: a list of terms whose sum bounds one reading
 * (each a rectangular half-width, or an expanded uncertainty U with its coverage factor k).
 * The form's rows (text, as typed) and the request body (AccuracyTerm[]) convert here.
 */
import type { Schemas } from "../api/client";
import { formatPlain } from "../format/quantity";

export type AccuracyKind = "ppm_of_reading" | "ppm_of_range" | "absolute";
export type Distribution = "rectangular" | "normal";

/** AccuracyTerm of the API (discriminated by `kind`). */
export type AccuracyTermBody = Schemas["PpmOfReading"] | Schemas["PpmOfRange"] | Schemas["Absolute"];

/** k of a term when none applies (a rectangular term ignores it): the API's default. */
const DEFAULT_K = 2;

/** A term as read back (the server fills in the defaults). */
export interface AccuracyTermRead {
  kind: AccuracyKind;
  ppm?: number | null;
  range?: number | null;
  value?: number | null;
  unit?: string | null;
  distribution?: Distribution | null;
  coverage_factor?: number | null;
  note?: string | null;
}

export const ACCURACY_KINDS: readonly AccuracyKind[] = ["ppm_of_reading", "ppm_of_range", "absolute"];

export const accuracyKindName: Record<AccuracyKind, string> = {
  ppm_of_reading: "ppm of reading",
  ppm_of_range: "ppm of range",
  absolute: "absolute",
};

/** One row of the form, as typed. */
export interface AccuracyRow {
  kind: AccuracyKind;
  ppm: string;
  range: string;
  value: string;
  unit: string;
  distribution: Distribution;
  coverageFactor: string;
  note: string;
}

export const newAccuracyRow = (kind: AccuracyKind = "ppm_of_reading"): AccuracyRow => ({
  kind,
  ppm: "",
  range: "",
  value: "",
  unit: "",
  distribution: "rectangular",
  coverageFactor: "2",
  note: "",
});

/** A number typed; blank is NaN, which goes out as null and the server names the field. */
const number = (text: string): number => (text.trim() === "" ? Number.NaN : Number(text));

/** The term of one row: only the fields of its kind; k as typed for a normal distribution. */
export function accuracyTerm(row: AccuracyRow): AccuracyTermBody {
  const common = {
    distribution: row.distribution,
    coverage_factor: row.distribution === "normal" ? number(row.coverageFactor) : DEFAULT_K,
    note: row.note.trim(),
  };
  switch (row.kind) {
    case "ppm_of_reading":
      return { kind: "ppm_of_reading", ppm: number(row.ppm), ...common };
    case "ppm_of_range":
      return { kind: "ppm_of_range", ppm: number(row.ppm), range: number(row.range), unit: row.unit.trim(), ...common };
    case "absolute":
      return { kind: "absolute", value: number(row.value), unit: row.unit.trim(), ...common };
  }
}

/** The `accuracy` of a request: null (not specified) when there are no rows. */
export function accuracyBody(rows: readonly AccuracyRow[]): AccuracyTermBody[] | null {
  return rows.length === 0 ? null : rows.map(accuracyTerm);
}

/** The term as a person reads it: "±5 ppm of reading", "±2 ppm of the 10 V range", "±0.1 nT". */
export function describeTerm(term: AccuracyTermRead): string {
  const n = (v: number | null | undefined) => (typeof v === "number" ? formatPlain(v, 6) : "?");
  switch (term.kind) {
    case "ppm_of_reading":
      return `±${n(term.ppm)} ppm of reading`;
    case "ppm_of_range":
      return `±${n(term.ppm)} ppm of the ${n(term.range)} ${term.unit ?? ""} range`.replace(/ {2,}/g, " ");
    case "absolute":
      return `±${n(term.value)} ${term.unit ?? ""}`.trim();
  }
}

/** How the bound is read: a rectangular half-width, or U with its k for a normal term. */
export function describeDistribution(term: AccuracyTermRead): string {
  if (term.distribution === "normal") {
    return `normal, expanded uncertainty U (k = ${formatPlain(term.coverage_factor ?? 2, 3)})`;
  }
  return "rectangular, half-width";
}
