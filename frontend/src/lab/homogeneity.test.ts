import { describe, expect, it } from "vitest";

import { heatmapData, heatmapLayout, heatmapTraces, planeAxes } from "./homogeneity";

const map = {
  plane: "xz",
  axis: "X",
  x_m: [-0.1, 0, 0.1],
  y_m: [-0.05, 0.05],
  relative_deviation_ppm: [
    [120, 3, null],
    [2500, 0, Number.NaN],
  ],
  homogeneous_radius_m: 0.08,
};

describe("homogeneity heatmap", () => {
  it("names the plane's axes", () => {
    expect(planeAxes("xz")).toEqual(["x", "z"]);
    expect(planeAxes("yz")).toEqual(["y", "z"]);
  });

  it("shapes positions in mm, rows following y, missing values as gaps", () => {
    const data = heatmapData(map);
    expect(data.x_mm).toEqual([-100, 0, 100]);
    expect(data.y_mm).toEqual([-50, 50]);
    expect(data.z_ppm).toEqual([
      [120, 3, null],
      [2500, 0, null],
    ]);
    expect(data.radius_mm).toBe(80);
    // a deviation that is never negative: colours from 0, saturating at 1000 ppm
    expect([data.signed, data.zmin, data.zmax, data.saturated, data.maxAbsPpm]).toEqual([false, 0, 1000, true, 2500]);
  });

  it("gives a signed deviation a symmetric range and contours at ±100 ppm", () => {
    const data = heatmapData({ ...map, relative_deviation_ppm: [[-40, 10, 60], [5, 0, 1]] });
    expect([data.signed, data.zmin, data.zmax, data.saturated]).toEqual([true, -100, 100, false]);
    const [heatmap, contour] = heatmapTraces(data, "xz");
    expect(heatmap!.type).toBe("heatmap");
    expect(contour!.contours).toMatchObject({ start: -100, end: 100, size: 200, coloring: "none" });
  });

  it("draws the homogeneous radius as a circle, none without one", () => {
    const layout = heatmapLayout(heatmapData(map), "xz");
    expect(layout.shapes).toEqual([expect.objectContaining({ type: "circle", x0: -80, x1: 80, y0: -80, y1: 80 })]);
    expect(heatmapLayout(heatmapData({ ...map, homogeneous_radius_m: null }), "xz").shapes).toEqual([]);
    expect((layout.yaxis as { title: { text: string } }).title.text).toBe("z (mm)");
  });
});
