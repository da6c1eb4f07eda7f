import { describe, expect, it } from "vitest";

import { repetitionsOf } from "./RepetitionPlot";
import { describeKey, detailRows, formatDetailValue, labelOf, repetitionSeries, unitSlug } from "./resultDetails";

// what the coil-constant solver stores (backend runs/solving/), shortened
const COIL_CONSTANT = {
  quantity: "coil constant",
  unit: "nT/A",
  details: {
    method: "closed form per repetition (thesis eq. 20)",
    coverage: "t-distribution, 19 degrees of freedom",
    n: 3,
    n_effective: 2.71828,
    degrees_of_freedom: 2,
    std_dev_nt_per_a: 0.1234567,
    per_repetition_nt_per_a: [46498.1, null, 46498.3],
    repetition_time_s: [10, 20, 30],
    excluded: [[1, "ambient drift 25 nT > 20 nT"]],
    samples_per_step: Array.from({ length: 61 }, () => 18),
    steps_without_readings: [],
    gum_validated: true,
  },
};

describe("detail keys", () => {
  it("reads the unit from the key's suffix", () => {
    expect(describeKey("std_dev_nt_per_a")).toEqual({ name: "std dev", unit: "nT/A" });
    expect(describeKey("angle_deg")).toEqual({ name: "angle", unit: "°" });
    expect(describeKey("n")).toEqual({ name: "n", unit: null });
    expect(labelOf("residual_rms_nt")).toBe("Residual RMS (nT)");
    expect(labelOf("n_effective")).toBe("n effective");
    expect(labelOf("n")).toBe("n");
    expect(labelOf("quietest_hour_utc")).toBe("Quietest hour UTC");
  });

  it("spells units as keys do", () => {
    expect(unitSlug("nT/A")).toBe("nt_per_a");
    expect(unitSlug("°")).toBe("deg");
    expect(unitSlug("nT")).toBe("nt");
    expect(unitSlug("µT")).toBe("ut");
  });
});

describe("detailRows", () => {
  it("lists scalars and short lists; leaves out long lists, plotted series and what is shown elsewhere", () => {
    const rows = detailRows(COIL_CONSTANT.details);
    expect(rows.map((r) => r.key)).toEqual([
      "n",
      "n_effective",
      "degrees_of_freedom",
      "std_dev_nt_per_a",
      "repetition_time_s",
      "steps_without_readings",
      "gum_validated",
    ]);
    const value = Object.fromEntries(rows.map((r) => [r.key, r.value]));
    expect(value["n_effective"]).toBe("2.71828");
    expect(value["std_dev_nt_per_a"]).toBe("0.1234567");
    expect(value["repetition_time_s"]).toBe("10, 20, 30");
    expect(value["steps_without_readings"]).toBe("none");
    expect(value["gum_validated"]).toBe("yes");
  });

  it("reads tuples, small dicts and nulls", () => {
    expect(formatDetailValue([[1, "drift"], [4, "quality"]])).toBe("(1, drift), (4, quality)");
    expect(formatDetailValue({ X: 46498.1, Y: 46800 })).toBe("X = 46498.1, Y = 46800");
    expect(formatDetailValue(null)).toBe("—");
    expect(formatDetailValue(-0.25)).toBe("−0.25");
    expect(formatDetailValue(1.5e-7)).toBe("1.500e-7");
    expect(formatDetailValue({ nested: { too: "deep" } })).toBeNull();
  });
});

describe("repetitionSeries", () => {
  it("takes the series in the result's unit as the result's own", () => {
    const series = repetitionSeries(COIL_CONSTANT);
    expect(series).toEqual([
      { key: "per_repetition_nt_per_a", quantity: "coil constant", unit: "nT/A", main: true, values: [46498.1, null, 46498.3] },
    ]);
    expect(repetitionsOf(COIL_CONSTANT.details, series[0]!.key)).toEqual({
      index: [0, 2],
      value: [46498.1, 46498.3],
      excludedIndex: [1],
      excludedReason: ["ambient drift 25 nT > 20 nT"],
    });
  });

  it("plots the other per-repetition series of a procedure with their own unit", () => {
    const series = repetitionSeries({
      quantity: "angle between axes X and Y",
      unit: "deg",
      details: {
        per_repetition_deg: [90.01, 90.02],
        per_repetition_ambient_elevation_deg: [64.1, 64.2],
        per_repetition_vectors: [[1, 2, 3]], // not a series of numbers: not plotted
      },
    });
    expect(series.map((s) => [s.key, s.quantity, s.unit, s.main])).toEqual([
      ["per_repetition_deg", "angle between axes X and Y", "deg", true],
      ["per_repetition_ambient_elevation_deg", "ambient elevation", "°", false],
    ]);
  });
});

describe("detailRows of the other solvers", () => {
  it("reads an orthogonality result's details: notes as lines, a dict one level down", () => {
    const rows = detailRows({
      method: "corrected double-coil model",
      uncertainty_basis: "type A: s/sqrt(n_eff) over the repetitions",
      axes: ["X", "Y"],
      n: 2,
      std_dev_deg: 0.0021,
      per_repetition_deg: [90.01, 90.012],
      repetitions: [{ repetition: 0, angle_deg: 90.01, steps: [1, 2, 3, 4] }],
      ambient_elevation_deg: 64.25,
      coil: { constants_nt_per_a: { X: 46500, Y: 48140 }, notes: ["approximate constants: the coil system's own"] },
      notes: ["only 2 repetitions: type A from so few is rough", "ok"],
    });
    const byKey = Object.fromEntries(rows.map((r) => [r.key, r]));
    expect(Object.keys(byKey)).toEqual([
      "uncertainty_basis",
      "axes",
      "n",
      "std_dev_deg",
      "ambient_elevation_deg",
      "coil.constants_nt_per_a",
      "coil.notes",
      "notes",
    ]);
    expect(byKey["axes"]!.value).toBe("X, Y");
    expect(byKey["ambient_elevation_deg"]!.label).toBe("Ambient elevation (°)");
    expect(byKey["coil.constants_nt_per_a"]).toMatchObject({
      label: "Coil: constants (nT/A)",
      value: "X = 46500, Y = 48140",
    });
    expect(byKey["notes"]!.lines).toEqual(["only 2 repetitions: type A from so few is rough", "ok"]);
  });
});
