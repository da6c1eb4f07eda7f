/**
 * Coil systems as the create and edit forms need them: the kinds (the constructors of the
 * backend's science/homogeneity.py) with readable names, which size each kind's geometry is
 * given by (the radius of circular coils, the side of square ones), and the request bodies
 * built from the forms' text. Pure: no React, no fetching.
 */
import { nullableNumber, numberText, optionalNumber } from "../format/numberText";

export const COIL_SYSTEM_KINDS = [
  "helmholtz",
  "square_helmholtz",
  "braunbek",
  "maxwell",
  "lee_whiting",
  "merritt_3",
  "merritt_4",
  "alldred_scollar",
  "rubens",
  "custom",
] as const;

export type CoilSystemKind = (typeof COIL_SYSTEM_KINDS)[number];

export const kindName: Record<CoilSystemKind, string> = {
  helmholtz: "Helmholtz pair (circular)",
  square_helmholtz: "Helmholtz pair (square)",
  braunbek: "Braunbek, four circular coils",
  maxwell: "Maxwell, three circular coils",
  lee_whiting: "Lee-Whiting, four circular coils",
  merritt_3: "Merritt, three square coils",
  merritt_4: "Merritt, four square coils",
  alldred_scollar: "Alldred–Scollar, four square coils",
  rubens: "Rubens, five square coils",
  custom: "Custom (no standard geometry)",
};

/** The readable name of a kind; an unknown one (older records) as it is. */
export const kindLabel = (kind: string): string =>
  (kindName as Record<string, string | undefined>)[kind] ?? kind;

export type GeometrySize = "radius_m" | "side_m";

/** The size a kind's geometry is given by; null for custom (no geometry). */
export function geometrySize(kind: string): GeometrySize | null {
  switch (kind) {
    case "helmholtz":
    case "braunbek":
    case "maxwell":
    case "lee_whiting":
      return "radius_m";
    case "square_helmholtz":
    case "merritt_3":
    case "merritt_4":
    case "alldred_scollar":
    case "rubens":
      return "side_m";
    default:
      return null;
  }
}

export const geometrySizeLabel: Record<GeometrySize, string> = {
  radius_m: "Coil radius (m)",
  side_m: "Coil side (m)",
};

export const geometryHint: Partial<Record<CoilSystemKind, string>> = {
  braunbek: "The radius of the larger, inner pair (a2); the outer pair has a2/1.309.",
  maxwell: "The radius of the centre coil.",
  alldred_scollar: "The side of the inner pair; the outer pair has 0.955 of it.",
};

export interface Geometry {
  radius_m?: number | null;
  side_m?: number | null;
  turns?: number | null;
}

export interface GeometryText {
  size: string;
  turns: string;
}

export const emptyGeometry: GeometryText = { size: "", turns: "" };

/** The form's text of a stored geometry (either size fills the one field). */
export function geometryTextOf(geometry: Geometry | null | undefined): GeometryText {
  if (!geometry) return emptyGeometry;
  return {
    size: numberText(geometry.radius_m ?? geometry.side_m),
    turns: numberText(geometry.turns),
  };
}

/**
 * The geometry of the request body: `{radius_m}` or `{side_m}` as the kind takes it, plus
 * `turns` if given; null for custom, or when neither size nor turns is given (then no
 * homogeneity map). Turns without a size are sent as they are, for the server to say so.
 */
export function geometryBody(kind: string, text: GeometryText): Geometry | null {
  const size = geometrySize(kind);
  if (size === null) return null;
  const value = optionalNumber(text.size);
  const turns = optionalNumber(text.turns);
  if (value === undefined && turns === undefined) return null;
  const geometry: Geometry = {};
  if (value !== undefined) geometry[size] = value;
  if (turns !== undefined) geometry.turns = turns;
  return geometry;
}

export interface AxisText {
  name: string;
  orientation: string;
  approxConstant: string;
  resistance: string;
  inductance: string;
  maxCurrent: string;
  maxPower: string;
}

export const MAX_AXES = 3;

const AXIS_DEFAULTS: [name: string, orientation: string][] = [
  ["X", "N-S"],
  ["Y", "E-W"],
  ["Z", "vertical"],
];

/** A new axis row: the next of X (N-S), Y (E-W), Z (vertical). */
export function newAxis(index: number): AxisText {
  const [name, orientation] = AXIS_DEFAULTS[index] ?? ["", ""];
  return { name, orientation, approxConstant: "", resistance: "", inductance: "", maxCurrent: "", maxPower: "" };
}

export interface CoilSystemFormValues {
  name: string;
  kind: CoilSystemKind;
  description: string;
  geometry: GeometryText;
  /** "" for none, else the site's id */
  siteId: string;
  axes: AxisText[];
}

export const initialCoilSystemForm = (): CoilSystemFormValues => ({
  name: "",
  kind: "helmholtz",
  description: "",
  geometry: emptyGeometry,
  siteId: "",
  axes: [newAxis(0), newAxis(1), newAxis(2)],
});

export interface AxisBody {
  name: string;
  orientation: string;
  approx_constant_nt_per_a: number;
  resistance_ohm: number;
  max_current_a: number;
  max_power_w?: number;
  inductance_h?: number;
}

export interface CoilSystemCreateBody {
  name: string;
  kind: CoilSystemKind;
  description: string;
  geometry: Geometry | null;
  site_id?: number;
  axes: AxisBody[];
}

/** A required number: blank is sent as null so that the server names the field. */
const required = (text: string): number => (optionalNumber(text) ?? null) as number;

export function axisBody(axis: AxisText): AxisBody {
  const body: AxisBody = {
    name: axis.name.trim(),
    orientation: axis.orientation.trim(),
    approx_constant_nt_per_a: required(axis.approxConstant),
    resistance_ohm: required(axis.resistance),
    max_current_a: required(axis.maxCurrent),
  };
  const power = optionalNumber(axis.maxPower);
  const inductance = optionalNumber(axis.inductance);
  if (power !== undefined) body.max_power_w = power;
  if (inductance !== undefined) body.inductance_h = inductance;
  return body;
}

/** POST /coil-systems. */
export function coilSystemCreateBody(values: CoilSystemFormValues): CoilSystemCreateBody {
  const body: CoilSystemCreateBody = {
    name: values.name.trim(),
    kind: values.kind,
    description: values.description.trim(),
    geometry: geometryBody(values.kind, values.geometry),
    axes: values.axes.map(axisBody),
  };
  const site = optionalNumber(values.siteId);
  if (site !== undefined) body.site_id = site;
  return body;
}

export interface CoilSystemLike {
  name: string;
  kind: string;
  description?: string;
  geometry?: Geometry | null;
  site_id?: number | null;
  version: number;
}

export interface CoilSystemEditValues {
  name: string;
  description: string;
  geometry: GeometryText;
  siteId: string;
}

export function coilSystemEditOf(system: CoilSystemLike): CoilSystemEditValues {
  return {
    name: system.name,
    description: system.description ?? "",
    geometry: geometryTextOf(system.geometry),
    siteId: system.site_id === null || system.site_id === undefined ? "" : String(system.site_id),
  };
}

export interface CoilSystemPatchBody {
  version: number;
  name?: string;
  description?: string;
  site_id?: number | null;
  geometry?: Geometry | null;
}

/** Geometries compare by their numbers (the server may spell a missing one as null). */
const geometryKey = (g: Geometry | null | undefined): string =>
  g ? JSON.stringify([g.radius_m ?? null, g.side_m ?? null, g.turns ?? null]) : "null";

/** PATCH /coil-systems/{id}: the version read and what changed (no site / no geometry = null). */
export function coilSystemPatchBody(values: CoilSystemEditValues, system: CoilSystemLike): CoilSystemPatchBody {
  const body: CoilSystemPatchBody = { version: system.version };
  if (values.name.trim() !== system.name) body.name = values.name.trim();
  if (values.description.trim() !== (system.description ?? "")) body.description = values.description.trim();
  const site = nullableNumber(values.siteId);
  if (site !== (system.site_id ?? null)) body.site_id = site;
  const geometry = geometryBody(system.kind, values.geometry);
  if (geometryKey(geometry) !== geometryKey(system.geometry)) body.geometry = geometry;
  return body;
}

/** "radius 0.5 m, 10 turns", "side 1.2 m", or null without a geometry. */
export function describeGeometry(geometry: Geometry | null | undefined): string | null {
  if (!geometry) return null;
  const parts: string[] = [];
  if (typeof geometry.radius_m === "number") parts.push(`radius ${geometry.radius_m} m`);
  if (typeof geometry.side_m === "number") parts.push(`side ${geometry.side_m} m`);
  if (typeof geometry.turns === "number") parts.push(`${geometry.turns} turn${geometry.turns === 1 ? "" : "s"}`);
  return parts.length ? parts.join(", ") : null;
}
