/**
 * The covariance matrix of a joint fit, when a result's details carry one (a `covariance…`
 * entry {parameters, matrix}, as parameter sets have it; or {names, matrix}), with the
 * correlation matrix derived from it. Pure.
 */

export interface CovarianceTable {
  key: string;
  names: string[];
  covariance: number[][];
  /** r_ij = c_ij / √(c_ii c_jj); null where a variance is 0 */
  correlation: (number | null)[][];
}

const isRecord = (v: unknown): v is Record<string, unknown> => v !== null && typeof v === "object" && !Array.isArray(v);
const finite = (v: unknown): v is number => typeof v === "number" && Number.isFinite(v);

/** A square matrix of finite numbers of size n, or null. */
function squareMatrix(value: unknown, n: number): number[][] | null {
  if (!Array.isArray(value) || value.length !== n) return null;
  if (!value.every((row) => Array.isArray(row) && row.length === n && row.every(finite))) return null;
  return value as number[][];
}

export function correlationOf(covariance: number[][]): (number | null)[][] {
  const sd = covariance.map((row, i) => Math.sqrt(row[i]!));
  return covariance.map((row, i) =>
    row.map((c, j) => (sd[i]! > 0 && sd[j]! > 0 ? (i === j ? 1 : c / (sd[i]! * sd[j]!)) : null)),
  );
}

/** Every covariance matrix of the details (top-level keys starting with "covariance"). */
export function covariancesOf(details: { [key: string]: unknown }): CovarianceTable[] {
  const out: CovarianceTable[] = [];
  for (const [key, value] of Object.entries(details)) {
    if (!key.startsWith("covariance") || !isRecord(value)) continue;
    const names = value["parameters"] ?? value["names"];
    if (!Array.isArray(names) || names.length === 0 || !names.every((n) => typeof n === "string")) continue;
    const matrix = squareMatrix(value["matrix"], names.length);
    if (!matrix) continue;
    out.push({ key, names: names as string[], covariance: matrix, correlation: correlationOf(matrix) });
  }
  return out;
}
