/**
 * Sites as the forms and the survey chart need them: the request bodies built from the forms'
 * text (create, edit with the version read, a survey entered in UTC) and the survey history
 * as chart series. Pure: no React, no fetching.
 */
import { nullableNumber, numberText, optionalNumber } from "../format/numberText";
import { parseUtc } from "../format/quantity";

export interface SiteLike {
  name: string;
  location?: string;
  latitude_deg?: number | null;
  longitude_deg?: number | null;
  elevation_m?: number | null;
  description?: string;
  version: number;
}

export interface SiteFormValues {
  name: string;
  location: string;
  latitude: string;
  longitude: string;
  elevation: string;
  description: string;
}

export const emptySiteForm: SiteFormValues = {
  name: "",
  location: "",
  latitude: "",
  longitude: "",
  elevation: "",
  description: "",
};

export function siteFormOf(site: SiteLike): SiteFormValues {
  return {
    name: site.name,
    location: site.location ?? "",
    latitude: numberText(site.latitude_deg),
    longitude: numberText(site.longitude_deg),
    elevation: numberText(site.elevation_m),
    description: site.description ?? "",
  };
}

export interface SiteCreateBody {
  name: string;
  location: string;
  latitude_deg?: number;
  longitude_deg?: number;
  elevation_m?: number;
  description: string;
}

/** POST /sites: blank coordinates are left out. */
export function siteCreateBody(values: SiteFormValues): SiteCreateBody {
  const body: SiteCreateBody = {
    name: values.name.trim(),
    location: values.location.trim(),
    description: values.description.trim(),
  };
  const latitude = optionalNumber(values.latitude);
  const longitude = optionalNumber(values.longitude);
  const elevation = optionalNumber(values.elevation);
  if (latitude !== undefined) body.latitude_deg = latitude;
  if (longitude !== undefined) body.longitude_deg = longitude;
  if (elevation !== undefined) body.elevation_m = elevation;
  return body;
}

export interface SitePatchBody {
  version: number;
  name?: string;
  location?: string;
  latitude_deg?: number | null;
  longitude_deg?: number | null;
  elevation_m?: number | null;
  description?: string;
}

/** PATCH /sites/{id}: the version read and only what changed (a cleared coordinate is null). */
export function sitePatchBody(values: SiteFormValues, site: SiteLike): SitePatchBody {
  const body: SitePatchBody = { version: site.version };
  const before = siteFormOf(site);
  if (values.name.trim() !== before.name) body.name = values.name.trim();
  if (values.location.trim() !== before.location) body.location = values.location.trim();
  if (values.description.trim() !== before.description) body.description = values.description.trim();
  if (values.latitude.trim() !== before.latitude) body.latitude_deg = nullableNumber(values.latitude);
  if (values.longitude.trim() !== before.longitude) body.longitude_deg = nullableNumber(values.longitude);
  if (values.elevation.trim() !== before.elevation) body.elevation_m = nullableNumber(values.elevation);
  return body;
}

/** True when the edit form changes nothing (the body would carry only the version). */
export const isUnchanged = (body: { version: number }): boolean => Object.keys(body).length === 1;

export interface SurveyFormValues {
  /** as a datetime-local input gives it, read as UTC: "2026-03-14T09:26" or with seconds */
  measuredAt: string;
  magnitude: string;
  inclination: string;
  declination: string;
  noise: string;
  note: string;
}

/** "2026-03-14T09:26", the minute now in UTC, for a datetime-local input. */
export function utcInputNow(now: Date = new Date()): string {
  return now.toISOString().slice(0, 16);
}

export const emptySurveyForm = (now: Date = new Date()): SurveyFormValues => ({
  measuredAt: utcInputNow(now),
  magnitude: "",
  inclination: "",
  declination: "",
  noise: "",
  note: "",
});

/**
 * A datetime-local value read as UTC: "2026-03-14T09:26" → "2026-03-14T09:26:00Z". Text that
 * is not a local date-time is passed on as it is for the server to refuse (blank stays blank).
 */
export function utcFromInput(text: string): string {
  const trimmed = text.trim();
  const match = /^(\d{4}-\d{2}-\d{2})[T ](\d{2}:\d{2})(:\d{2}(?:\.\d+)?)?$/.exec(trimmed);
  if (!match) return trimmed;
  return `${match[1]}T${match[2]}${match[3] ?? ":00"}Z`;
}

export interface SurveyCreateBody {
  measured_at: string;
  magnitude_nt?: number;
  inclination_deg?: number;
  declination_deg?: number;
  noise_peak_to_peak_nt?: number;
  note: string;
}

/** POST /sites/{id}/surveys: the time in UTC, the quantities given (the server wants one). */
export function surveyCreateBody(values: SurveyFormValues): SurveyCreateBody {
  const body: SurveyCreateBody = { measured_at: utcFromInput(values.measuredAt), note: values.note.trim() };
  const quantities: [keyof SurveyCreateBody, string][] = [
    ["magnitude_nt", values.magnitude],
    ["inclination_deg", values.inclination],
    ["declination_deg", values.declination],
    ["noise_peak_to_peak_nt", values.noise],
  ];
  for (const [key, text] of quantities) {
    const value = optionalNumber(text);
    if (value !== undefined) (body as unknown as Record<string, unknown>)[key] = value;
  }
  return body;
}

export interface SurveyLike {
  id: number;
  measured_at: string;
  magnitude_nt?: number | null;
  inclination_deg?: number | null;
  declination_deg?: number | null;
  noise_peak_to_peak_nt?: number | null;
  source: string;
  run_id?: number | null;
}

/**
 * A time as plotly's date axes should show it: "2026-03-14 09:26:53.000", UTC without a zone.
 * (plotly shows milliseconds since the epoch in the browser's zone, and strings as written.)
 */
export const plotlyUtc = (ms: number): string => new Date(ms).toISOString().replace("T", " ").replace("Z", "");

/** A date-axis range that shows a lone survey with a day either side (null: let plotly choose). */
export function singleTimeRange(times_ms: readonly number[]): [string, string] | null {
  const distinct = new Set(times_ms);
  if (distinct.size !== 1) return null;
  const t = times_ms[0]!;
  const day = 86_400_000;
  return [plotlyUtc(t - day), plotlyUtc(t + day)];
}

export interface SurveyPoints {
  /** milliseconds since 1970-01-01 UTC, oldest first */
  time_ms: number[];
  /** the same times for plotly (plotlyUtc) */
  time_utc: string[];
  value: number[];
  source: string[];
  /** plotly marker symbol per point: entered ● / from a run ◆ */
  symbol: string[];
  runId: (number | null)[];
}

export const SOURCE_SYMBOL: Record<string, string> = { entered: "circle", run: "diamond" };

/** The surveys that give `quantity`, oldest first, as points for a chart. */
export function surveyPoints(
  surveys: readonly SurveyLike[],
  quantity: "magnitude_nt" | "noise_peak_to_peak_nt",
): SurveyPoints {
  const out: SurveyPoints = { time_ms: [], time_utc: [], value: [], source: [], symbol: [], runId: [] };
  const sorted = surveys
    .map((s) => ({ s, t: parseUtc(s.measured_at) }))
    .filter(({ s, t }) => Number.isFinite(t) && typeof s[quantity] === "number" && Number.isFinite(s[quantity]))
    .sort((a, b) => a.t - b.t || a.s.id - b.s.id);
  for (const { s, t } of sorted) {
    out.time_ms.push(t);
    out.time_utc.push(plotlyUtc(t));
    out.value.push(s[quantity] as number);
    out.source.push(s.source === "run" ? "from run" : "entered");
    out.symbol.push(SOURCE_SYMBOL[s.source] ?? "circle");
    out.runId.push(s.run_id ?? null);
  }
  return out;
}
