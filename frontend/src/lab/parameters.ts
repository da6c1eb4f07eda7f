/**
 * A coil system's calibrated parameters over its versions (parameter sets): which parameters
 * there are (coil constants per axis in nT/A, angles between axis pairs in degrees), one
 * parameter's drift across versions with its ±2u band, as plotly traces. Pure.
 */
import type { PlotData } from "../plot/Plot";

export interface Estimate {
  value: number;
  standard_uncertainty: number;
}

export interface ParameterSetLike {
  id: number;
  version: number;
  constants: { [key: string]: unknown };
  angles: { [key: string]: unknown };
  source_run_ids: number[];
  approved_by_email: string | null;
  approved_at: string;
  note: string;
}

export type ParameterGroup = "constants" | "angles";

export interface Parameter {
  /** "constants.X", "angles.XY" */
  id: string;
  group: ParameterGroup;
  name: string;
  label: string;
  unit: string;
  /** decimals that suit the quantity in tables */
  decimals: number;
}

export const COVERAGE = 2;

const isEstimate = (value: unknown): value is Estimate =>
  value !== null &&
  typeof value === "object" &&
  typeof (value as Estimate).value === "number" &&
  Number.isFinite((value as Estimate).value) &&
  typeof (value as Estimate).standard_uncertainty === "number";

export function parameterOf(group: ParameterGroup, name: string): Parameter {
  return group === "constants"
    ? { id: `constants.${name}`, group, name, label: `Coil constant ${name}`, unit: "nT/A", decimals: 3 }
    : { id: `angles.${name}`, group, name, label: `Angle ${name}`, unit: "°", decimals: 4 };
}

/** The estimate of `parameter` in one set, or undefined. */
export function estimateIn(set: Pick<ParameterSetLike, "constants" | "angles">, parameter: Parameter): Estimate | undefined {
  const value = (set[parameter.group] as Record<string, unknown>)[parameter.name];
  return isEstimate(value) ? value : undefined;
}

/** Every parameter any version has: the constants by axis name, then the angles by pair. */
export function parametersOf(sets: readonly Pick<ParameterSetLike, "constants" | "angles">[]): Parameter[] {
  const names = (group: ParameterGroup) =>
    [...new Set(sets.flatMap((s) => Object.keys(s[group] ?? {}).filter((k) => isEstimate((s[group] as Record<string, unknown>)[k]))))]
      .sort((a, b) => a.localeCompare(b));
  return [
    ...names("constants").map((n) => parameterOf("constants", n)),
    ...names("angles").map((n) => parameterOf("angles", n)),
  ];
}

export interface DriftSeries {
  parameter: Parameter;
  /** the versions that have the parameter, oldest first */
  version: number[];
  value: number[];
  u: number[];
  lower: number[];
  upper: number[];
  approvedAt: string[];
}

/** One parameter across the versions that have it, with value ± 2u. */
export function driftSeries(sets: readonly ParameterSetLike[], parameter: Parameter): DriftSeries {
  const out: DriftSeries = { parameter, version: [], value: [], u: [], lower: [], upper: [], approvedAt: [] };
  for (const set of [...sets].sort((a, b) => a.version - b.version)) {
    const estimate = estimateIn(set, parameter);
    if (!estimate) continue;
    const u = Number.isFinite(estimate.standard_uncertainty) ? Math.abs(estimate.standard_uncertainty) : 0;
    out.version.push(set.version);
    out.value.push(estimate.value);
    out.u.push(u);
    out.lower.push(estimate.value - COVERAGE * u);
    out.upper.push(estimate.value + COVERAGE * u);
    out.approvedAt.push(set.approved_at);
  }
  return out;
}

/**
 * The traces of a drift chart: the ±2u band as one closed polygon (upper edge forwards,
 * lower edge back) and the value as a line with markers. A single version gets a band of
 * ±0.3 versions around it, so that it shows.
 */
export function driftTraces(series: DriftSeries): PlotData[] {
  const { version, value, u, lower, upper } = series;
  const unit = series.parameter.unit;
  const single = version.length === 1;
  const bandX = single ? [version[0]! - 0.3, version[0]! + 0.3] : version;
  const bandUpper = single ? [upper[0]!, upper[0]!] : upper;
  const bandLower = single ? [lower[0]!, lower[0]!] : lower;
  return [
    {
      type: "scatter",
      mode: "lines",
      x: [...bandX, ...bandX.slice().reverse()],
      y: [...bandUpper, ...bandLower.slice().reverse()],
      fill: "toself",
      fillcolor: "rgba(31, 95, 168, 0.15)",
      line: { width: 0 },
      name: `±${COVERAGE}u`,
      hoverinfo: "skip",
    },
    {
      type: "scatter",
      mode: "lines+markers",
      x: version,
      y: value,
      customdata: u,
      line: { color: "#1f5fa8" },
      marker: { color: "#1f5fa8", size: 8 },
      name: "value",
      hovertemplate: `version %{x}: %{y:.7~g} ${unit}, u = %{customdata:.3~g} ${unit}<extra></extra>`,
    },
  ];
}
