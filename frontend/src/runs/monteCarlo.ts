/**
 * A result's Monte Carlo propagation (details.monte_carlo, JCGM 101; backend
 * runs/solving/) made ready to draw: the histogram's bars, the two 95 % coverage intervals
 * (probabilistically symmetric and shortest), the GUM interval and the validation verdict. Pure.
 */

export type Interval = [low: number, high: number];

export interface HistogramBars {
  /** bar centres */
  x: number[];
  width: number[];
  counts: number[];
}

export interface MonteCarloSummary {
  trials: number | null;
  seed: number | null;
  mean: number | null;
  standardUncertainty: number | null;
  interval: Interval | null;
  shortest: Interval | null;
  gumInterval: Interval | null;
  gumValidated: boolean | null;
  validation: { dLow: number; dHigh: number; tolerance: number } | null;
  histogram: HistogramBars | null;
  /** trials beyond the histogram's range (it spans the central part; the tails are counted) */
  outsideHistogram: number | null;
}

const isRecord = (v: unknown): v is Record<string, unknown> => v !== null && typeof v === "object" && !Array.isArray(v);
const finite = (v: unknown): v is number => typeof v === "number" && Number.isFinite(v);
const numberOr = (v: unknown): number | null => (finite(v) ? v : null);

function intervalOf(v: unknown): Interval | null {
  if (!Array.isArray(v) || v.length !== 2 || !finite(v[0]) || !finite(v[1]) || v[0] > v[1]) return null;
  return [v[0], v[1]];
}

/**
 * The bars of a histogram given as `edges` (n + 1, increasing) and `counts` (n); null when the
 * two do not fit together.
 */
export function histogramBars(edges: unknown, counts: unknown): HistogramBars | null {
  if (!Array.isArray(edges) || !Array.isArray(counts) || counts.length === 0) return null;
  if (edges.length !== counts.length + 1 || !edges.every(finite) || !counts.every(finite)) return null;
  const e = edges as number[];
  const out: HistogramBars = { x: [], width: [], counts: [...(counts as number[])] };
  for (let i = 0; i < counts.length; i++) {
    const width = e[i + 1]! - e[i]!;
    if (!(width > 0)) return null;
    out.x.push(e[i]! + width / 2);
    out.width.push(width);
  }
  return out;
}

/** The Monte Carlo of a result's details, or null when it has none. */
export function monteCarloOf(details: { [key: string]: unknown }): MonteCarloSummary | null {
  const mc = details["monte_carlo"];
  if (!isRecord(mc)) return null;
  const histogram = isRecord(mc["histogram"]) ? histogramBars(mc["histogram"]["edges"], mc["histogram"]["counts"]) : null;
  const v = isRecord(mc["validation"]) ? mc["validation"] : null;
  const validated = typeof mc["gum_validated"] === "boolean" ? mc["gum_validated"] : typeof details["gum_validated"] === "boolean" ? details["gum_validated"] : null;
  return {
    trials: numberOr(mc["trials"]),
    seed: numberOr(mc["seed"]),
    mean: numberOr(mc["mean"]),
    standardUncertainty: numberOr(mc["standard_uncertainty"]),
    interval: intervalOf(mc["interval_95"]),
    shortest: intervalOf(mc["shortest_interval_95"]),
    gumInterval: intervalOf(mc["gum_interval_95"]),
    gumValidated: validated,
    validation:
      v && finite(v["d_low"]) && finite(v["d_high"]) && finite(v["tolerance"])
        ? { dLow: v["d_low"], dHigh: v["d_high"], tolerance: v["tolerance"] }
        : null,
    histogram,
    outsideHistogram: isRecord(mc["histogram"]) ? numberOr(mc["histogram"]["outside"]) : null,
  };
}

const g = (x: number) => Number(x.toPrecision(2)).toString();

/** The GUM-validation verdict (JCGM 101 §8) as a sentence. */
export function verdictText(mc: Pick<MonteCarloSummary, "gumValidated" | "validation">): string {
  const numbers = mc.validation
    ? ` (|d_low| = ${g(Math.abs(mc.validation.dLow))}, |d_high| = ${g(Math.abs(mc.validation.dHigh))}, tolerance δ = ${g(mc.validation.tolerance)})`
    : "";
  if (mc.gumValidated === true) {
    return `GUM validated: the GUM 95 % interval agrees with the Monte Carlo interval within the tolerance${numbers}.`;
  }
  if (mc.gumValidated === false) {
    return `GUM not validated: the GUM 95 % interval differs from the Monte Carlo interval by more than the tolerance${numbers}; the Monte Carlo interval is the better statement.`;
  }
  return "The GUM validation was not evaluated.";
}

/** A vertical line from 0 to `top` at x, as the x/y of a plotly line trace. */
export const verticalLine = (x: number, top: number): { x: number[]; y: number[] } => ({ x: [x, x], y: [0, top] });
