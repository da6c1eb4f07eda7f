import { describe, expect, it } from "vitest";

import { driftSeries, driftTraces, parameterOf, parametersOf } from "./parameters";

const set = (version: number, constants: Record<string, unknown>, angles: Record<string, unknown> = {}) => ({
  id: version * 10,
  version,
  constants,
  angles,
  source_run_ids: [],
  approved_by_email: "rev@lab",
  approved_at: `2026-0${version}-01T00:00:00Z`,
  note: "",
});

const sets = [
  set(2, { X: { value: 46498.2, standard_uncertainty: 0.2 }, Y: { value: 48140, standard_uncertainty: 1 } },
      { XY: { value: 89.99, standard_uncertainty: 0.001 } }),
  set(1, { X: { value: 46498.0, standard_uncertainty: 0.3 } }),
  set(3, { X: { value: 46498.1, standard_uncertainty: 0.25 }, Y: { value: 48141, standard_uncertainty: 1 } },
      { XY: { value: 89.988, standard_uncertainty: 0.0012 } }),
];

describe("parameters across versions", () => {
  it("lists the constants, then the angles, each by name", () => {
    expect(parametersOf(sets).map((p) => [p.id, p.label, p.unit])).toEqual([
      ["constants.X", "Coil constant X", "nT/A"],
      ["constants.Y", "Coil constant Y", "nT/A"],
      ["angles.XY", "Angle XY", "°"],
    ]);
  });

  it("takes one parameter's versions in order with value ± 2u", () => {
    const x = driftSeries(sets, parameterOf("constants", "X"));
    expect(x.version).toEqual([1, 2, 3]);
    expect(x.value).toEqual([46498.0, 46498.2, 46498.1]);
    expect(x.lower[0]).toBeCloseTo(46497.4, 9);
    expect(x.upper[1]).toBeCloseTo(46498.6, 9);
    // a parameter a version lacks is left out of that version
    expect(driftSeries(sets, parameterOf("angles", "XY")).version).toEqual([2, 3]);
  });

  it("draws the band as one closed polygon around the value line", () => {
    const [band, line] = driftTraces(driftSeries(sets, parameterOf("constants", "Y")));
    expect(band!.fill).toBe("toself");
    expect(band!.x).toEqual([2, 3, 3, 2]);
    expect(band!.y).toEqual([48142, 48143, 48139, 48138]);
    expect(line!.x).toEqual([2, 3]);
    expect(line!.y).toEqual([48140, 48141]);
  });

  it("widens the band of a single version so that it shows", () => {
    const only = driftSeries([sets[1]!], parameterOf("constants", "X"));
    const [band] = driftTraces(only);
    expect(band!.x).toEqual([0.7, 1.3, 1.3, 0.7]);
  });
});
