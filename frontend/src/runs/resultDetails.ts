/**
 * A result's `details` (a dict whose keys depend on the procedure and solver) made readable:
 * keys become labels with units ("std_dev_nt_per_a" → "Std dev (nT/A)"), scalars and short
 * lists become text, and the `per_repetition_*` series are found for plotting. Pure.
 */
import type { Schemas } from "../api/client";

type Result = Schemas["ResultRead"];
type Details = Result["details"];

export const PER_REPETITION_PREFIX = "per_repetition_";
/** Lists longer than this are left to plots and downloads, not the table. */
export const SHORT_LIST = 10;
/**
 * Shown elsewhere on the run page (notes, the excluded list, the Monte Carlo figure, the
 * uncertainty budget panel) or plotted.
 */
const SHOWN_ELSEWHERE = new Set(["method", "coverage", "excluded", "monte_carlo", "budget"]);

/** Unit suffixes of detail keys, longest first so that "_nt_per_a" wins over "_a". */
const UNIT_SUFFIXES: [suffix: string, unit: string][] = [
  ["_nt_per_a", "nT/A"],
  ["_ut_per_a", "µT/A"],
  ["_nt_per_ut", "nT/µT"],
  ["_ppm", "ppm"],
  ["_pct", "%"],
  ["_deg", "°"],
  ["_rad", "rad"],
  ["_ohm", "Ω"],
  ["_nt", "nT"],
  ["_ut", "µT"],
  ["_ma", "mA"],
  ["_a", "A"],
  ["_v", "V"],
  ["_w", "W"],
  ["_s", "s"],
];

/** Words written as they are, whatever the position. */
const WORDS: Record<string, string> = {
  gum: "GUM",
  mc: "Monte Carlo",
  rms: "RMS",
  dof: "degrees of freedom",
  utc: "UTC",
  dut: "DUT",
};

/** The name and unit a detail key stands for: "std_dev_nt_per_a" → {name: "std dev", unit: "nT/A"}. */
export function describeKey(key: string): { name: string; unit: string | null } {
  let stem = key;
  let unit: string | null = null;
  for (const [suffix, symbol] of UNIT_SUFFIXES) {
    if (stem.length > suffix.length && stem.endsWith(suffix)) {
      stem = stem.slice(0, -suffix.length);
      unit = symbol;
      break;
    }
  }
  const name = stem
    .split("_")
    .filter(Boolean)
    .map((word) => WORDS[word] ?? word)
    .join(" ");
  return { name, unit };
}

/** "Std dev (nT/A)", "Lag1 autocorrelation"; a symbol stays as it is: "n", "n effective". */
export function labelOf(key: string): string {
  const { name, unit } = describeKey(key);
  const symbol = /^[a-z](?: |$)/.test(name);
  const text = symbol ? name : name.charAt(0).toUpperCase() + name.slice(1);
  return unit ? `${text} (${unit})` : text;
}

const numberFormat = new Intl.NumberFormat("en-GB", { maximumSignificantDigits: 7, useGrouping: false });

/** A number as the table shows it: integers whole, others to 7 significant digits. */
export function formatDetailNumber(value: number): string {
  if (!Number.isFinite(value)) return String(value);
  if (Number.isInteger(value)) return String(value);
  const abs = Math.abs(value);
  if (abs !== 0 && (abs < 1e-4 || abs >= 1e9)) return value.toPrecision(4);
  return numberFormat.format(value).replace("-", "−");
}

type Scalar = number | string | boolean | null;
const isScalar = (value: unknown): value is Scalar =>
  value === null || ["number", "string", "boolean"].includes(typeof value);

function formatScalar(value: Scalar): string {
  if (value === null) return "—";
  if (typeof value === "boolean") return value ? "yes" : "no";
  if (typeof value === "number") return formatDetailNumber(value);
  return value;
}

/**
 * The text of a detail's value when it is short enough for a table: a scalar, a list of at most
 * SHORT_LIST scalars (or of short tuples of scalars), or a small dict of scalars. Null otherwise.
 */
export function formatDetailValue(value: unknown): string | null {
  if (isScalar(value)) return formatScalar(value);
  if (Array.isArray(value)) {
    if (value.length === 0) return "none";
    if (value.length > SHORT_LIST) return null;
    if (value.every(isScalar)) return value.map(formatScalar).join(", ");
    if (value.every((item) => Array.isArray(item) && item.length <= 4 && item.every(isScalar))) {
      return value.map((item) => `(${(item as Scalar[]).map(formatScalar).join(", ")})`).join(", ");
    }
    return null;
  }
  if (value && typeof value === "object") {
    const entries = Object.entries(value);
    if (entries.length === 0 || entries.length > SHORT_LIST || !entries.every(([, v]) => isScalar(v))) return null;
    return entries.map(([k, v]) => `${k} = ${formatScalar(v as Scalar)}`).join(", ");
  }
  return null;
}

export interface DetailRow {
  key: string;
  label: string;
  value: string;
  /** notes and other sentences: one per line */
  lines?: string[];
}

/** Sentences (notes, reasons): listed one per line rather than joined. */
const isSentences = (value: unknown): value is string[] =>
  Array.isArray(value) &&
  value.length > 0 &&
  value.length <= SHORT_LIST &&
  value.every((item) => typeof item === "string") &&
  value.some((item) => (item as string).length > 30);

function rowOf(key: string, label: string, raw: unknown): DetailRow | null {
  if (isSentences(raw)) return { key, label, value: raw.join(" "), lines: raw };
  const value = formatDetailValue(raw);
  return value === null ? null : { key, label, value };
}

const isRecord = (value: unknown): value is Record<string, unknown> =>
  value !== null && typeof value === "object" && !Array.isArray(value);

/**
 * The rows of the details table, in the solver's order: scalars, short lists, small dicts, and
 * the readable entries of a dict one level down ("Coil: constants (nT/A)"). Long lists, deeper
 * structures, the plotted series and what the page shows elsewhere are left out.
 */
export function detailRows(details: Details): DetailRow[] {
  const rows: DetailRow[] = [];
  for (const [key, raw] of Object.entries(details)) {
    if (SHOWN_ELSEWHERE.has(key) || isPerRepetition(key, raw)) continue;
    const row = rowOf(key, labelOf(key), raw);
    if (row) rows.push(row);
    else if (isRecord(raw) && Object.keys(raw).length <= 2 * SHORT_LIST) {
      for (const [child, value] of Object.entries(raw)) {
        const label = `${labelOf(key)}: ${labelOf(child).replace(/^./, (c) => c.toLowerCase())}`;
        const nested = rowOf(`${key}.${child}`, label, value);
        if (nested) rows.push(nested);
      }
    }
  }
  return rows;
}

/** A `per_repetition_*` entry that is a series of numbers (null for a repetition without one). */
function isPerRepetition(key: string, value: unknown): value is (number | null)[] {
  return (
    key.startsWith(PER_REPETITION_PREFIX) &&
    Array.isArray(value) &&
    value.length > 0 &&
    value.every((v) => v === null || typeof v === "number")
  );
}

/** The unit as a key suffix spells it: "nT/A" → "nt_per_a", "°" → "deg". */
export function unitSlug(unit: string): string {
  return unit
    .trim()
    .replace(/°/g, "deg")
    .replace(/µ|μ/g, "u")
    .replace(/%/g, "pct")
    .replace(/Ω/g, "ohm")
    .replace(/\//g, "_per_")
    .toLowerCase()
    .replace(/[^a-z0-9]+/g, "_")
    .replace(/^_|_$/g, "");
}

export interface RepetitionSeries {
  key: string;
  /** what one value is: the result's quantity for its own series, else from the key */
  quantity: string;
  unit: string;
  /** the series of the result itself: plotted with the result and its U band */
  main: boolean;
  values: (number | null)[];
}

/**
 * The per-repetition series of a result's details. The one whose unit suffix is the result's
 * (or the only one) is the result's own: `per_repetition_nt_per_a` of a coil constant.
 */
export function repetitionSeries(result: Pick<Result, "quantity" | "unit" | "details">): RepetitionSeries[] {
  const found = Object.entries(result.details).filter(([key, value]) => isPerRepetition(key, value)) as [
    string,
    (number | null)[],
  ][];
  const own = `${PER_REPETITION_PREFIX}${unitSlug(result.unit)}`;
  const mainKey = found.some(([key]) => key === own) ? own : found.length === 1 ? found[0]![0] : null;
  return found.map(([key, values]) => {
    if (key === mainKey) return { key, quantity: result.quantity, unit: result.unit, main: true, values };
    const { name, unit } = describeKey(key.slice(PER_REPETITION_PREFIX.length));
    return { key, quantity: name || key, unit: unit ?? "", main: false, values };
  });
}
