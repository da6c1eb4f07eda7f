import { describe, expect, it } from "vitest";

import {
  COIL_SYSTEM_KINDS,
  coilSystemCreateBody,
  coilSystemEditOf,
  coilSystemPatchBody,
  describeGeometry,
  geometryBody,
  geometrySize,
  initialCoilSystemForm,
  kindLabel,
  newAxis,
} from "./coilSystemForm";

describe("geometry per kind", () => {
  it("gives circular kinds a radius, square kinds a side, custom none", () => {
    expect(COIL_SYSTEM_KINDS.map((k) => [k, geometrySize(k)])).toEqual([
      ["helmholtz", "radius_m"],
      ["square_helmholtz", "side_m"],
      ["braunbek", "radius_m"],
      ["maxwell", "radius_m"],
      ["lee_whiting", "radius_m"],
      ["merritt_3", "side_m"],
      ["merritt_4", "side_m"],
      ["alldred_scollar", "side_m"],
      ["rubens", "side_m"],
      ["custom", null],
    ]);
    expect(kindLabel("braunbek")).toBe("Braunbek, four circular coils");
    expect(kindLabel("something_else")).toBe("something_else");
  });

  it("builds the geometry the kind takes, with turns when given", () => {
    expect(geometryBody("braunbek", { size: "0.5", turns: "" })).toEqual({ radius_m: 0.5 });
    expect(geometryBody("merritt_4", { size: "1.2", turns: "30" })).toEqual({ side_m: 1.2, turns: 30 });
    expect(geometryBody("helmholtz", { size: "", turns: "" })).toBeNull();
    expect(geometryBody("custom", { size: "1", turns: "2" })).toBeNull();
    // turns alone go to the server, which says the size is missing
    expect(geometryBody("rubens", { size: "", turns: "4" })).toEqual({ turns: 4 });
  });
});

describe("coil system bodies", () => {
  it("builds the create body with geometry, site and axes", () => {
    const values = initialCoilSystemForm();
    values.name = " Square S1 ";
    values.kind = "square_helmholtz";
    values.geometry = { size: "2", turns: "" };
    values.siteId = "4";
    values.axes = [
      { ...newAxis(0), approxConstant: "30000", resistance: "5", maxCurrent: "2", inductance: "0.01" },
    ];
    expect(coilSystemCreateBody(values)).toEqual({
      name: "Square S1",
      kind: "square_helmholtz",
      description: "",
      geometry: { side_m: 2 },
      site_id: 4,
      axes: [
        {
          name: "X",
          orientation: "N-S",
          approx_constant_nt_per_a: 30000,
          resistance_ohm: 5,
          max_current_a: 2,
          inductance_h: 0.01,
        },
      ],
    });
  });

  it("sends a blank required axis value as null (the server names the field)", () => {
    const values = initialCoilSystemForm();
    const body = coilSystemCreateBody(values);
    expect(body.geometry).toBeNull();
    expect(body.site_id).toBeUndefined();
    expect(body.axes.map((a) => a.name)).toEqual(["X", "Y", "Z"]);
    expect(body.axes[0]!.max_current_a).toBeNull();
  });

  it("patches what changed with the version read", () => {
    const system = {
      name: "B1",
      kind: "braunbek",
      description: "",
      geometry: { radius_m: 0.5, turns: null },
      site_id: 2,
      version: 5,
    };
    const unchanged = coilSystemEditOf(system);
    expect(coilSystemPatchBody(unchanged, system)).toEqual({ version: 5 });
    expect(coilSystemPatchBody({ ...unchanged, siteId: "", geometry: { size: "0.6", turns: "10" } }, system)).toEqual({
      version: 5,
      site_id: null,
      geometry: { radius_m: 0.6, turns: 10 },
    });
    expect(coilSystemPatchBody({ ...unchanged, geometry: { size: "", turns: "" } }, system)).toEqual({
      version: 5,
      geometry: null,
    });
  });

  it("describes a geometry", () => {
    expect(describeGeometry({ radius_m: 0.5, turns: 10 })).toBe("radius 0.5 m, 10 turns");
    expect(describeGeometry({ side_m: 1.2, turns: null })).toBe("side 1.2 m");
    expect(describeGeometry(null)).toBeNull();
  });
});
