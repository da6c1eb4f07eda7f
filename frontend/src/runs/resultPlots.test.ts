import { describe, expect, it } from "vitest";

import { covariancesOf } from "./covariance";
import { repetitionsOf } from "./RepetitionPlot";
import { mean, repetitionAxis, residualsOf } from "./resultPlots";

describe("the time axis of the repetitions", () => {
  it("uses the repetitions' times in seconds when every one has a time", () => {
    expect(repetitionAxis({ repetition_time_s: [5, 15, 25] }, 3)).toEqual({
      x: [5, 15, 25],
      title: "Time since the first step (s, station clock)",
      time: true,
      unit: "s",
    });
  });

  it("switches to minutes for long runs", () => {
    const axis = repetitionAxis({ repetition_time_s: [0, 600, 1200] }, 3);
    expect(axis.x).toEqual([0, 10, 20]);
    expect(axis.unit).toBe("min");
  });

  it("falls back to the repetition number", () => {
    for (const details of [{}, { repetition_time_s: [1, 2] }, { repetition_time_s: [1, null, 3] }]) {
      const axis = repetitionAxis(details, 3);
      expect(axis.x).toEqual([0, 1, 2]);
      expect(axis.time).toBe(false);
      expect(axis.title).toBe("Repetition");
    }
  });
});

describe("residuals", () => {
  it("are each used repetition minus the mean of those used", () => {
    const reps = repetitionsOf({
      per_repetition_nt_per_a: [46498.1, 46510.0, 46498.3, 46498.2],
      excluded: [[1, "ambient drift 25 nT > 20 nT"]],
    });
    const r = residualsOf(reps);
    expect(r.index).toEqual([0, 2, 3]);
    expect(r.mean).toBeCloseTo(46498.2, 9);
    expect(r.residual[0]).toBeCloseTo(-0.1, 9);
    expect(r.residual[1]).toBeCloseTo(0.1, 9);
    expect(r.residual[2]).toBeCloseTo(0, 9);
    expect(r.residual.reduce((s, v) => s + v, 0)).toBeCloseTo(0, 9);
  });

  it("of nothing are nothing", () => {
    expect(residualsOf({ index: [], value: [] })).toEqual({ index: [], residual: [], mean: Number.NaN });
    expect(mean([])).toBeNaN();
  });
});

describe("covariance of a joint fit", () => {
  it("reads {parameters, matrix} and derives the correlation", () => {
    const [table, ...rest] = covariancesOf({
      covariance: { parameters: ["S_X", "alpha_XY"], matrix: [[4, 0.6], [0.6, 0.25]] },
      n: 3,
    });
    expect(rest).toEqual([]);
    expect(table!.names).toEqual(["S_X", "alpha_XY"]);
    expect(table!.correlation[0]![0]).toBe(1);
    expect(table!.correlation[0]![1]).toBeCloseTo(0.6 / (2 * 0.5), 12);
    expect(table!.correlation[1]![0]).toBeCloseTo(0.6, 12);
  });

  it("leaves out matrices that do not fit their names, and a zero variance has no correlation", () => {
    expect(covariancesOf({ covariance: { parameters: ["a", "b"], matrix: [[1, 0]] } })).toEqual([]);
    expect(covariancesOf({ covariance: { parameters: ["a"], matrix: [["x"]] } })).toEqual([]);
    expect(covariancesOf({ covariance_deg2: [[1]] })).toEqual([]);
    const [table] = covariancesOf({ covariance_deg2: { names: ["a", "b"], matrix: [[0, 0], [0, 1]] } });
    expect(table!.correlation[0]).toEqual([null, null]);
    expect(table!.correlation[1]![1]).toBe(1);
  });
});
