/** How a site's place and ambient field read in lists and facts. */
import { formatPlain } from "../format/quantity";

/** "52.2964° N, 10.4609° E, 80 m", or "—" without coordinates. */
export function formatCoordinates(site: {
  latitude_deg?: number | null;
  longitude_deg?: number | null;
  elevation_m?: number | null;
}): string {
  const parts: string[] = [];
  const lat = site.latitude_deg;
  const lon = site.longitude_deg;
  if (typeof lat === "number") parts.push(`${formatPlain(Math.abs(lat), 5)}° ${lat < 0 ? "S" : "N"}`);
  if (typeof lon === "number") parts.push(`${formatPlain(Math.abs(lon), 5)}° ${lon < 0 ? "W" : "E"}`);
  if (typeof site.elevation_m === "number") parts.push(`${formatPlain(site.elevation_m, 1)} m`);
  return parts.length ? parts.join(", ") : "—";
}

/** "49512.3 nT", or "—" when not surveyed. */
export function formatOptional(value: number | null | undefined, unit: string, decimals: number): string {
  return typeof value === "number" && Number.isFinite(value) ? `${formatPlain(value, decimals)} ${unit}` : "—";
}
