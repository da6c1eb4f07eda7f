/**
 * Uncertainty budget rows (the contract's BudgetRow) as the tables and editors need them: the
 * uncertainty each row states (a half-width of a distribution, a standard uncertainty, or an
 * expanded uncertainty with its coverage factor), the standard uncertainty it stands for, the
 * editor's text and back, and the contribution bars of a solved result's budget. Pure.
 */
import { type AccuracyTermRead, describeTerm } from "../instruments/accuracy";

export const DISTRIBUTIONS = ["rectangular", "normal", "triangular", "arcsine"] as const;
export type Distribution = (typeof DISTRIBUTIONS)[number];

export interface BudgetRowLike {
  key: string;
  quantity?: string;
  symbol?: string;
  unit?: string;
  distribution?: string;
  /** the estimate, for a row that has one (the shunt's R) */
  value?: number | null;
  /** an instrument's accuracy specification: u is evaluated at the run's readings */
  accuracy?: AccuracyTermRead[] | null;
  half_width?: number | null;
  standard_uncertainty?: number | null;
  expanded_uncertainty?: number | null;
  coverage_factor?: number | null;
  source?: string;
  note?: string;
}

/** The source of the row the solve computes (repeatability, type A). */
export const TYPE_A_SOURCE = "type A (solve)";
export const isTypeA = (row: Pick<BudgetRowLike, "source">): boolean => row.source === TYPE_A_SOURCE;

/** How a row states its uncertainty. */
export type Spec = "half_width" | "standard_uncertainty" | "expanded_uncertainty" | "accuracy";

export const specName: Record<Spec, string> = {
  half_width: "half-width a",
  standard_uncertainty: "standard uncertainty u",
  expanded_uncertainty: "expanded uncertainty U",
  accuracy: "accuracy specification",
};

const given = (value: number | null | undefined): value is number =>
  typeof value === "number" && Number.isFinite(value);

/** The way a row states its uncertainty (a half-width if it has none). */
export function specOf(row: BudgetRowLike): Spec {
  if (given(row.standard_uncertainty)) return "standard_uncertainty";
  if (given(row.expanded_uncertainty)) return "expanded_uncertainty";
  if (Array.isArray(row.accuracy) && row.accuracy.length > 0) return "accuracy";
  return "half_width";
}

/** a → u: the divisor of each distribution's half-width (GUM 4.3.7–4.3.9). */
export const HALF_WIDTH_DIVISOR: Record<string, number> = {
  rectangular: Math.sqrt(3),
  triangular: Math.sqrt(6),
  arcsine: Math.SQRT2,
};

/** The standard uncertainty a row stands for, or null when it cannot be told. */
export function standardUncertaintyOf(row: BudgetRowLike): number | null {
  if (given(row.standard_uncertainty)) return row.standard_uncertainty;
  if (given(row.expanded_uncertainty)) {
    const k = given(row.coverage_factor) && row.coverage_factor > 0 ? row.coverage_factor : 2;
    return row.expanded_uncertainty / k;
  }
  if (given(row.half_width)) {
    const divisor = HALF_WIDTH_DIVISOR[row.distribution ?? "rectangular"];
    return divisor ? row.half_width / divisor : null;
  }
  return null;
}

/** An uncertainty-sized number to `digits` significant digits: 0.05773503 → "0.05774", 2e-6 → "0.000002". */
export function formatSignificant(value: number, digits = 4): string {
  if (!Number.isFinite(value)) return "—";
  const rounded = Number(value.toPrecision(digits));
  const abs = Math.abs(rounded);
  return abs !== 0 && abs < 1e-6 ? rounded.toExponential(digits - 1) : String(rounded);
}

const withUnit = (value: number, unit = "") => `${formatSignificant(value)}${unit ? ` ${unit}` : ""}`;

/** The terms of an accuracy specification: "±200 ppm of reading + ±5e-6 A". */
export const describeAccuracy = (terms: readonly AccuracyTermRead[]): string => terms.map(describeTerm).join(" + ");

/**
 * "a = 0.1 nT, rectangular", "u = 0.05 nT, normal", "U = 0.1 nT (k = 2), normal",
 * "accuracy ±0.1 nT (at the run's readings)", "type A, computed by the solve".
 */
export function describeUncertainty(row: BudgetRowLike): string {
  if (isTypeA(row)) return "type A, computed by the solve";
  const distribution = row.distribution ?? "rectangular";
  if (given(row.standard_uncertainty)) return `u = ${withUnit(row.standard_uncertainty, row.unit)}, ${distribution}`;
  if (given(row.expanded_uncertainty))
    return `U = ${withUnit(row.expanded_uncertainty, row.unit)} (k = ${formatSignificant(row.coverage_factor ?? 2, 3)}), ${distribution}`;
  if (Array.isArray(row.accuracy) && row.accuracy.length > 0)
    return `accuracy ${describeAccuracy(row.accuracy)} (at the run's readings)`;
  if (given(row.half_width)) return `a = ${withUnit(row.half_width, row.unit)}, ${distribution}`;
  return `not given, ${distribution}`;
}

/** "entered", "instrument: overhauser", "certificate: current source", "site". */
export function describeSource(source = ""): string {
  const [kind, what] = source.split(":", 2);
  if (!what) return source;
  return `${kind}: ${what.replace(/_/g, " ")}`;
}

export interface RowText {
  key: string;
  quantity: string;
  symbol: string;
  unit: string;
  distribution: string;
  spec: Spec;
  amount: string;
  coverageFactor: string;
  /** the estimate, for a row that has one ("" otherwise) */
  value: string;
  hasValue: boolean;
  source: string;
  note: string;
  /** the row as read (kept so that fields the editor does not show survive) */
  original: BudgetRowLike | null;
}

export function rowTextOf(row: BudgetRowLike): RowText {
  const spec = specOf(row);
  const amount = spec === "accuracy" ? null : row[spec];
  return {
    key: row.key,
    quantity: row.quantity ?? "",
    symbol: row.symbol ?? "",
    unit: row.unit ?? "",
    distribution: row.distribution ?? "rectangular",
    spec,
    amount: given(amount) ? String(amount) : "",
    coverageFactor: given(row.coverage_factor) ? String(row.coverage_factor) : "2",
    value: given(row.value) ? String(row.value) : "",
    hasValue: given(row.value),
    source: row.source ?? "entered",
    note: row.note ?? "",
    original: row,
  };
}

const numberOrText = (text: string): number => {
  const trimmed = text.trim();
  if (trimmed === "") return null as unknown as number;
  const value = Number(trimmed);
  return (Number.isFinite(value) ? value : trimmed) as number;
};

/** A row's uncertainty changed from what was read (then it is one the user entered). */
export function uncertaintyChanged(text: RowText): boolean {
  if (!text.original) return true;
  const before = rowTextOf(text.original);
  return (
    text.spec !== before.spec ||
    text.amount.trim() !== before.amount ||
    text.value.trim() !== before.value ||
    text.distribution !== before.distribution ||
    (text.spec === "expanded_uncertainty" && text.coverageFactor.trim() !== before.coverageFactor)
  );
}

/**
 * The row to send: the fields the editor shows, the uncertainty as the one spec chosen (the
 * others removed; an accuracy specification is kept as read), and what else the row as read
 * had. A type A row goes back as it was (the solve computes it). `enteredWhenChanged` (run
 * budgets): a row whose uncertainty was changed by hand says so, `source: "entered"`.
 */
export function rowOfText(text: RowText, { enteredWhenChanged = false } = {}): BudgetRowLike {
  if (text.original && isTypeA(text.original)) return text.original;
  const {
    half_width: _a,
    standard_uncertainty: _u,
    expanded_uncertainty: _U,
    coverage_factor: _k,
    accuracy,
    ...rest
  } = text.original ?? ({} as Partial<BudgetRowLike>);
  void [_a, _u, _U, _k];
  const row: BudgetRowLike = {
    ...rest,
    key: text.key.trim(),
    quantity: text.quantity.trim(),
    symbol: text.symbol.trim(),
    unit: text.unit.trim(),
    distribution: text.distribution,
    source: enteredWhenChanged && uncertaintyChanged(text) ? "entered" : text.source.trim(),
    note: text.note.trim(),
  };
  if (text.spec === "accuracy") row.accuracy = accuracy ?? null;
  else row[text.spec] = numberOrText(text.amount);
  if (text.spec === "expanded_uncertainty") row.coverage_factor = numberOrText(text.coverageFactor);
  if (text.hasValue) row.value = numberOrText(text.value);
  return row;
}

export interface ContributionBar {
  key: string;
  label: string;
  /** u_i(y) = |c_i| u(x_i), in the result's unit, when given */
  contribution: number | null;
  sensitivity: number | null;
  /** share of the combined variance, percent (0–100) */
  sharePct: number;
}

const isRecord = (value: unknown): value is Record<string, unknown> =>
  value !== null && typeof value === "object" && !Array.isArray(value);

const numberAt = (record: Record<string, unknown>, key: string): number | null =>
  typeof record[key] === "number" && Number.isFinite(record[key]) ? (record[key] as number) : null;

/**
 * The bars of a solved result's budget (`details.budget`: its rows, or an object with `rows`),
 * each with its share of the combined variance. Shares may be fractions or percent; without
 * shares they are the contributions squared over their sum.
 */
export function contributionBars(budget: unknown): ContributionBar[] {
  const rows = Array.isArray(budget) ? budget : isRecord(budget) && Array.isArray(budget["rows"]) ? budget["rows"] : [];
  const records = rows.filter(isRecord);
  const raw = records.map((r, i) => {
    const label = [r["quantity"], r["symbol"] ? `(${String(r["symbol"])})` : ""]
      .filter((part) => typeof part === "string" && part)
      .join(" ");
    return {
      key: typeof r["key"] === "string" ? r["key"] : String(i),
      label: label || (typeof r["key"] === "string" ? r["key"] : `row ${i + 1}`),
      contribution: numberAt(r, "contribution"),
      sensitivity: numberAt(r, "sensitivity"),
      share: numberAt(r, "share"),
    };
  });
  const shares = raw.map((r) => r.share);
  let pct: number[];
  if (shares.some((s) => s !== null)) {
    const max = Math.max(...shares.map((s) => s ?? 0));
    const scale = max > 1.0000001 ? 1 : 100;
    pct = shares.map((s) => (s ?? 0) * scale);
  } else {
    const squares = raw.map((r) => (r.contribution ?? 0) ** 2);
    const total = squares.reduce((a, b) => a + b, 0);
    pct = squares.map((s) => (total > 0 ? (100 * s) / total : 0));
  }
  return raw.map(({ share: _share, ...r }, i) => ({ ...r, sharePct: pct[i] ?? 0 }));
}

export interface SolvedBudgetSummary {
  version: number | null;
  model: string | null;
  combinedU: number | null;
  effectiveDof: number | null;
  k: number | null;
  expandedU: number | null;
}

/** What the solve says of the budget it used (`details.budget`), or null if it has no budget. */
export function solvedBudgetSummary(budget: unknown): SolvedBudgetSummary | null {
  if (!isRecord(budget)) return null;
  const text = (key: string) => (typeof budget[key] === "string" ? (budget[key] as string) : null);
  return {
    version: numberAt(budget, "version"),
    model: text("model"),
    combinedU: numberAt(budget, "combined_standard_uncertainty"),
    effectiveDof: numberAt(budget, "effective_degrees_of_freedom"),
    k: numberAt(budget, "coverage_factor_95"),
    expandedU: numberAt(budget, "expanded_uncertainty_95"),
  };
}
