/** Numbers with units and uncertainties, and UTC times, as the UI shows them. */

/**
 * Decimal places that show `uncertainty` with `significant` significant digits
 * (GUM 7.2.6: the value is rounded to the same place as its uncertainty).
 */
export function decimalsFor(uncertainty: number, significant = 2): number {
  if (!Number.isFinite(uncertainty) || uncertainty <= 0) return 2;
  const exponent = Math.floor(Math.log10(uncertainty));
  return Math.max(0, significant - 1 - exponent);
}

/** "46498.16 nT/A"; the unit is always shown. */
export function formatQuantity(value: number, unit: string, decimals: number): string {
  if (!Number.isFinite(value)) return `— ${unit}`;
  return `${value.toFixed(decimals)} ${unit}`;
}

/** A plain number with at most `maxDecimals` decimals and no trailing zeros: 2, 1.5, 0.95. */
export function formatPlain(value: number, maxDecimals = 3): string {
  return String(Number(value.toFixed(maxDecimals)));
}

export interface MeasurementResult {
  quantity: string;
  unit: string;
  value: number;
  standard_uncertainty: number;
  coverage_factor: number;
  expanded_uncertainty: number;
  details: { [key: string]: unknown };
}

/**
 * "Coil constant: 46498.16 nT/A, u = 0.12 nT/A, U (k=2) = 0.24 nT/A, n = 20".
 * Value and U are rounded at U's second significant digit, as on the certificate
 * (backend `gausslab/certificates/rounding.py`); u keeps its own two digits.
 */
export function formatResult(result: MeasurementResult): string {
  const decimals = decimalsFor(result.expanded_uncertainty);
  const quantity = result.quantity.charAt(0).toUpperCase() + result.quantity.slice(1);
  const parts = [
    `${quantity}: ${formatQuantity(result.value, result.unit, decimals)}`,
    `u = ${formatQuantity(
      result.standard_uncertainty,
      result.unit,
      decimalsFor(result.standard_uncertainty),
    )}`,
    `U (k=${formatPlain(result.coverage_factor, 2)}) = ${formatQuantity(
      result.expanded_uncertainty,
      result.unit,
      decimals,
    )}`,
  ];
  const n = result.details["n"];
  if (typeof n === "number") parts.push(`n = ${n}`);
  return parts.join(", ");
}

/** "46498.08 ± 0.03 nT/A (k=2)": value and expanded uncertainty, for lists. */
export function formatResultShort(result: MeasurementResult): string {
  const decimals = decimalsFor(result.expanded_uncertainty);
  return (
    `${result.value.toFixed(decimals)} ± ${formatQuantity(result.expanded_uncertainty, result.unit, decimals)}` +
    ` (k=${formatPlain(result.coverage_factor, 2)})`
  );
}

/** Milliseconds since the epoch of an API timestamp; one without a zone is UTC. */
export function parseUtc(iso: string): number {
  // Date.parse is only specified for milliseconds: cut microseconds to three digits.
  const trimmed = iso.replace(/(\.\d{3})\d+/, "$1");
  const hasZone = /(?:Z|[+-]\d{2}:?\d{2})$/i.test(trimmed);
  return Date.parse(hasZone ? trimmed : `${trimmed}Z`);
}

/** "2026-03-14 09:26:53 UTC". */
export function formatUtc(iso: string | null | undefined): string {
  if (!iso) return "—";
  const ms = parseUtc(iso);
  if (Number.isNaN(ms)) return iso;
  return `${new Date(ms).toISOString().slice(0, 19).replace("T", " ")} UTC`;
}

/** "20 min 20 s", "1 h 2 min", "45 s". */
export function formatDuration(seconds: number): string {
  const s = Math.round(seconds);
  const h = Math.floor(s / 3600);
  const m = Math.floor((s % 3600) / 60);
  const rest = s % 60;
  if (h) return m ? `${h} h ${m} min` : `${h} h`;
  if (m) return rest ? `${m} min ${rest} s` : `${m} min`;
  return `${rest} s`;
}
