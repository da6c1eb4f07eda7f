import { describe, expect, it } from "vitest";

import { histogramBars, monteCarloOf, verdictText, verticalLine } from "./monteCarlo";

// what the coil-constant solver stores in details.monte_carlo (backend runs/solving/), shortened
const MC = {
  trials: 200000,
  failed_trials: 0,
  seed: 20261214,
  mean: 46498.2,
  standard_uncertainty: 0.12,
  interval_95: [46497.96, 46498.44],
  shortest_interval_95: [46497.97, 46498.43],
  histogram: { edges: [46497.8, 46498.0, 46498.2, 46498.4, 46498.6], counts: [10, 90, 85, 15] },
  gum_interval_95: [46497.95, 46498.45],
  validation: { d_low: -0.01, d_high: 0.012, tolerance: 0.05, n_dig: 1, validated: true },
  gum_validated: true,
};

describe("histogram bars", () => {
  it("puts a bar at the centre of each bin with the bin's width", () => {
    const bars = histogramBars([0, 1, 3], [4, 6])!;
    expect(bars.x).toEqual([0.5, 2]);
    expect(bars.width).toEqual([1, 2]);
    expect(bars.counts).toEqual([4, 6]);
  });

  it("refuses edges and counts that do not fit together", () => {
    expect(histogramBars([0, 1], [1, 2])).toBeNull();
    expect(histogramBars([0, 1, 1], [1, 2])).toBeNull();
    expect(histogramBars([0, 2, 1], [1, 2])).toBeNull();
    expect(histogramBars(undefined, [1])).toBeNull();
    expect(histogramBars([0, 1], [])).toBeNull();
  });
});

describe("the Monte Carlo of a result", () => {
  it("reads both 95 % intervals, the GUM interval and the verdict", () => {
    const mc = monteCarloOf({ monte_carlo: MC })!;
    expect(mc.trials).toBe(200000);
    expect(mc.seed).toBe(20261214);
    expect(mc.interval).toEqual([46497.96, 46498.44]);
    expect(mc.shortest).toEqual([46497.97, 46498.43]);
    expect(mc.gumInterval).toEqual([46497.95, 46498.45]);
    expect(mc.gumValidated).toBe(true);
    expect(mc.validation).toEqual({ dLow: -0.01, dHigh: 0.012, tolerance: 0.05 });
    expect(mc.histogram!.x[0]).toBeCloseTo(46497.9, 9);
    expect(mc.histogram!.counts).toEqual([10, 90, 85, 15]);
  });

  it("counts the trials beyond the histogram's range", () => {
    const mc = monteCarloOf({ monte_carlo: { ...MC, histogram: { ...MC.histogram, outside: 17 } } })!;
    expect(mc.outsideHistogram).toBe(17);
    expect(monteCarloOf({ monte_carlo: MC })!.outsideHistogram).toBeNull();
  });

  it("is null without one, and leaves out what is missing or malformed", () => {
    expect(monteCarloOf({})).toBeNull();
    expect(monteCarloOf({ monte_carlo: null })).toBeNull();
    const mc = monteCarloOf({ monte_carlo: { interval_95: [2, 1], histogram: { edges: [0], counts: [1] } }, gum_validated: false })!;
    expect(mc.interval).toBeNull();
    expect(mc.shortest).toBeNull();
    expect(mc.histogram).toBeNull();
    expect(mc.gumValidated).toBe(false);
  });

  it("says the verdict with the numbers", () => {
    const mc = monteCarloOf({ monte_carlo: MC })!;
    expect(verdictText(mc)).toBe(
      "GUM validated: the GUM 95 % interval agrees with the Monte Carlo interval within the tolerance " +
        "(|d_low| = 0.01, |d_high| = 0.012, tolerance δ = 0.05).",
    );
    expect(verdictText({ gumValidated: false, validation: null })).toMatch(/^GUM not validated/);
    expect(verdictText({ gumValidated: null, validation: null })).toBe("The GUM validation was not evaluated.");
  });

  it("draws an interval's end as a vertical line from 0", () => {
    expect(verticalLine(3, 10)).toEqual({ x: [3, 3], y: [0, 10] });
  });
});
