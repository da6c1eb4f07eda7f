/**
 * A measurand of a comparison as the overlap chart (thesis Figs 22, 30, 31) and its table need
 * it: every laboratory's value relative to the reference with its ±U (k = 2) bar, the
 * reference's band, and the numbers of the table. Pure.
 */
import type { Entry, MeasurandComparison } from "./queries";

export interface OverlapPoint {
  /** the x category: the laboratory, made unique when a laboratory has several entries */
  label: string;
  laboratory: string;
  method: string;
  value: number;
  /** value − origin */
  difference: number;
  /** U at k = 2 */
  expandedK2: number;
  isReference: boolean;
  normalisedError: number | null;
  satisfactory: boolean | null;
}

export interface OverlapSeries {
  measurand: string;
  /** the value the chart is drawn relative to: the reference's (else the first entry's) */
  origin: number;
  hasReference: boolean;
  /** the reference's ±U (k = 2) around 0; null without a reference */
  band: [low: number, high: number] | null;
  points: OverlapPoint[];
}

/** U at k = 2 of a result stated at another k, through its standard uncertainty. */
export const expandedAtK2 = (entry: Pick<Entry, "expanded_uncertainty" | "coverage_factor">): number =>
  (entry.expanded_uncertainty / entry.coverage_factor) * 2;

function uniqueLabels(names: string[]): string[] {
  const seen = new Map<string, number>();
  return names.map((name) => {
    const n = (seen.get(name) ?? 0) + 1;
    seen.set(name, n);
    return n === 1 ? name : `${name} (${n})`;
  });
}

/**
 * The chart's series of a measurand: the reference first, then the others in the server's
 * order. Without a reference the server compares nothing: the measurand's `entries` are drawn
 * relative to the first of them.
 */
export function overlapSeries(m: MeasurandComparison, entries: readonly Entry[] = []): OverlapSeries {
  const reference = m.reference ?? null;
  type Row = Omit<OverlapPoint, "label" | "difference">;
  const rows: Row[] = [];
  if (reference) {
    rows.push({
      laboratory: reference.laboratory,
      method: reference.method,
      value: reference.value,
      expandedK2: m.reference_expanded_uncertainty_k2 ?? expandedAtK2(reference),
      isReference: true,
      normalisedError: null,
      satisfactory: null,
    });
    for (const o of m.outcomes) {
      rows.push({
        laboratory: o.entry.laboratory,
        method: o.entry.method,
        value: o.entry.value,
        expandedK2: o.expanded_uncertainty_k2,
        isReference: false,
        normalisedError: o.normalised_error,
        satisfactory: o.satisfactory,
      });
    }
  } else {
    for (const e of entries.filter((e) => e.measurand === m.measurand)) {
      rows.push({
        laboratory: e.laboratory,
        method: e.method,
        value: e.value,
        expandedK2: expandedAtK2(e),
        isReference: false,
        normalisedError: null,
        satisfactory: null,
      });
    }
  }
  const origin = rows[0]?.value ?? 0;
  const labels = uniqueLabels(rows.map((r) => r.laboratory));
  const refU = reference ? (rows[0]?.expandedK2 ?? 0) : null;
  return {
    measurand: m.measurand,
    origin,
    hasReference: reference !== null,
    band: refU === null ? null : [-refU, refU],
    points: rows.map((r, i) => ({ ...r, label: labels[i]!, difference: r.value - origin })),
  };
}

/** "−0.28": E_n to two decimals with a real minus sign. */
export function formatSigned(value: number, decimals = 2): string {
  const text = Math.abs(value).toFixed(decimals);
  return value < 0 && Number(text) !== 0 ? `−${text}` : text;
}

/** The y range that holds every bar and the band, with a tenth to spare. */
export function overlapRange(series: OverlapSeries): [number, number] {
  const lows = series.points.map((p) => p.difference - p.expandedK2);
  const highs = series.points.map((p) => p.difference + p.expandedK2);
  if (series.band) {
    lows.push(series.band[0]);
    highs.push(series.band[1]);
  }
  if (lows.length === 0) return [-1, 1];
  const low = Math.min(...lows);
  const high = Math.max(...highs);
  const span = Math.max(high - low, 1e-12);
  return [low - 0.1 * span, high + 0.1 * span];
}
