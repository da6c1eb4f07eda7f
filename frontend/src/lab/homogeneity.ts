/**
 * A coil system's homogeneity map (GET /coil-systems/{id}/homogeneity-map) as a plotly heatmap:
 * positions in mm, colour = relative deviation of the mapped field component in ppm, a
 * contour at the 100 ppm level(s) and the homogeneous radius as a circle. Pure.
 */
import type { PlotData, PlotLayout } from "../plot/Plot";

export type Plane = "xy" | "xz" | "yz";
export const PLANES: readonly Plane[] = ["xy", "xz", "yz"];

export interface HomogeneityMapLike {
  plane: string;
  axis: string;
  x_m: number[];
  y_m: number[];
  /** rows follow y_m, columns x_m */
  relative_deviation_ppm: (number | null)[][];
  homogeneous_radius_m: number | null;
}

/** The deviation the contour marks, ppm. */
export const CONTOUR_PPM = 100;
/** Colours saturate beyond this, so that the centre's structure stays visible, ppm. */
export const COLOUR_LIMIT_PPM = 1000;

/** The coordinates a plane's horizontal and vertical axes are: "xz" → ["x", "z"]. */
export function planeAxes(plane: string): [string, string] {
  const [h = "x", v = "y"] = plane.split("");
  return [h, v];
}

export interface HeatmapData {
  x_mm: number[];
  y_mm: number[];
  /** rows follow y; null where there is no finite value */
  z_ppm: (number | null)[][];
  /** whether any value is negative (a signed deviation of a component) */
  signed: boolean;
  /** the colour range: [−limit, limit] when signed, else [0, limit] */
  zmin: number;
  zmax: number;
  /** true when values lie beyond the colour range */
  saturated: boolean;
  maxAbsPpm: number;
  radius_mm: number | null;
}

const mm = (m: number) => m * 1000;

export function heatmapData(map: HomogeneityMapLike, limitPpm = COLOUR_LIMIT_PPM): HeatmapData {
  const z = map.relative_deviation_ppm.map((row) =>
    row.map((v) => (typeof v === "number" && Number.isFinite(v) ? v : null)),
  );
  const finite = z.flat().filter((v): v is number => v !== null);
  const maxAbs = finite.reduce((m, v) => Math.max(m, Math.abs(v)), 0);
  const signed = finite.some((v) => v < 0);
  // at least the contour level, at most the limit
  const limit = Math.min(Math.max(maxAbs, CONTOUR_PPM), limitPpm);
  const radius = map.homogeneous_radius_m;
  return {
    x_mm: map.x_m.map(mm),
    y_mm: map.y_m.map(mm),
    z_ppm: z,
    signed,
    zmin: signed ? -limit : 0,
    zmax: limit,
    saturated: maxAbs > limit,
    maxAbsPpm: maxAbs,
    radius_mm: typeof radius === "number" && Number.isFinite(radius) && radius > 0 ? mm(radius) : null,
  };
}

/** The heatmap and the contour at ±100 ppm (only +100 for a deviation that is never negative). */
export function heatmapTraces(data: HeatmapData, plane: string): PlotData[] {
  const [h, v] = planeAxes(plane);
  const heatmap: PlotData = {
    type: "heatmap",
    x: data.x_mm,
    y: data.y_mm,
    z: data.z_ppm as number[][],
    zmin: data.zmin,
    zmax: data.zmax,
    colorscale: data.signed ? "RdBu" : "Viridis",
    reversescale: data.signed,
    colorbar: { title: { text: "ppm" } },
    name: "deviation",
    hovertemplate: `${h} %{x:.1f} mm, ${v} %{y:.1f} mm: %{z:.4~g} ppm<extra></extra>`,
  };
  const contour: PlotData = {
    type: "contour",
    x: data.x_mm,
    y: data.y_mm,
    z: data.z_ppm as number[][],
    contours: data.signed
      ? { coloring: "none", start: -CONTOUR_PPM, end: CONTOUR_PPM, size: 2 * CONTOUR_PPM, showlabels: true }
      : { coloring: "none", start: CONTOUR_PPM, end: CONTOUR_PPM, size: CONTOUR_PPM, showlabels: true },
    line: { color: "#000", width: 1.5 },
    showscale: false,
    name: `${CONTOUR_PPM} ppm`,
    hoverinfo: "skip",
  };
  return [heatmap, contour];
}

/** Axis titles, equal scales and the homogeneous radius as a dashed circle. */
export function heatmapLayout(data: HeatmapData, plane: string): PlotLayout {
  const [h, v] = planeAxes(plane);
  const r = data.radius_mm;
  return {
    margin: { l: 70, r: 20, t: 16, b: 56 },
    xaxis: { title: { text: `${h} (mm)` }, zeroline: false, constrain: "domain" },
    yaxis: { title: { text: `${v} (mm)` }, zeroline: false, scaleanchor: "x", scaleratio: 1 },
    shapes:
      r === null
        ? []
        : [
            {
              type: "circle",
              xref: "x",
              yref: "y",
              x0: -r,
              x1: r,
              y0: -r,
              y1: r,
              line: { color: "#333", width: 2, dash: "dash" },
            },
          ],
  };
}
