import { describe, expect, it } from "vitest";

import { comparisonBody, emptyEntryForm, entryBody } from "./entryForm";
import { expandedAtK2, formatSigned, overlapRange, overlapSeries } from "./overlap";
import type { Entry, MeasurandComparison } from "./queries";

// thesis Table 14, axis X: PTB's NMR (reference) and ours, both at k = 1, as the server answers
const PTB: Entry = {
  id: 1, measurand: "X (N-S)", laboratory: "PTB", method: "NMR in the compensated field",
  value: 46499.14, expanded_uncertainty: 1.4, coverage_factor: 1, is_reference: true, run_id: null, note: "thesis Table 14",
};
const OURS: Entry = {
  id: 2, measurand: "X (N-S)", laboratory: "Gausslab (thesis)", method: "scalar calibration",
  value: 46498.16, expanded_uncertainty: 1.07, coverage_factor: 1, is_reference: false, run_id: null, note: "",
};
const X: MeasurandComparison = {
  measurand: "X (N-S)",
  reference: PTB,
  reference_expanded_uncertainty_k2: 2.8,
  outcomes: [
    {
      entry: OURS, expanded_uncertainty_k2: 2.14, difference: 46498.16 - 46499.14,
      relative_difference_ppm: -21.08, normalised_error: -0.2781, satisfactory: true, bands_overlap: true,
    },
  ],
};

describe("the overlap chart of a measurand", () => {
  it("draws the reference first at 0 with its band, the others relative to it", () => {
    const s = overlapSeries(X);
    expect(s.origin).toBe(46499.14);
    expect(s.hasReference).toBe(true);
    expect(s.band).toEqual([-2.8, 2.8]);
    expect(s.points.map((p) => p.label)).toEqual(["PTB", "Gausslab (thesis)"]);
    expect(s.points[0]).toMatchObject({ difference: 0, expandedK2: 2.8, isReference: true, normalisedError: null });
    expect(s.points[1]!.difference).toBeCloseTo(-0.98, 9);
    expect(s.points[1]).toMatchObject({ expandedK2: 2.14, normalisedError: -0.2781, satisfactory: true });
  });

  it("holds every bar and the band in its y range", () => {
    const [low, high] = overlapRange(overlapSeries(X));
    expect(low).toBeLessThan(-0.98 - 2.14);
    expect(high).toBeGreaterThan(2.8);
  });

  it("without a reference draws the measurand's entries relative to the first", () => {
    const other: Entry = { ...OURS, id: 3, laboratory: "PTB", is_reference: false, value: 46500.0, coverage_factor: 2, expanded_uncertainty: 3 };
    const s = overlapSeries(
      { measurand: "X (N-S)", reference: null, reference_expanded_uncertainty_k2: null, outcomes: [] },
      [OURS, other, { ...OURS, id: 4, measurand: "Y (E-W)" }],
    );
    expect(s.hasReference).toBe(false);
    expect(s.band).toBeNull();
    expect(s.origin).toBe(46498.16);
    expect(s.points.map((p) => p.expandedK2)).toEqual([2.14, 3]);
    expect(s.points[1]!.difference).toBeCloseTo(1.84, 9);
  });

  it("keeps the x categories apart when a laboratory has several entries", () => {
    const twice: MeasurandComparison = { ...X, outcomes: [X.outcomes[0]!, { ...X.outcomes[0]!, entry: { ...OURS, id: 9 } }] };
    expect(overlapSeries(twice).points.map((p) => p.label)).toEqual(["PTB", "Gausslab (thesis)", "Gausslab (thesis) (2)"]);
  });

  it("brings U to k = 2 through the standard uncertainty", () => {
    expect(expandedAtK2({ expanded_uncertainty: 1.07, coverage_factor: 1 })).toBeCloseTo(2.14, 12);
    expect(expandedAtK2({ expanded_uncertainty: 3, coverage_factor: 3 })).toBe(2);
  });

  it("writes E_n with a real minus sign", () => {
    expect(formatSigned(-0.2781)).toBe("−0.28");
    expect(formatSigned(0.2781)).toBe("0.28");
    expect(formatSigned(-0.001)).toBe("0.00");
  });
});

describe("the add-entry form", () => {
  it("sends numbers as numbers and leaves blank ones out", () => {
    expect(
      entryBody({ ...emptyEntryForm, measurand: " X (N-S) ", laboratory: "PTB", method: "NMR", value: "46499.14",
        expandedUncertainty: "1.4", coverageFactor: "1", isReference: true }),
    ).toEqual({
      measurand: "X (N-S)", laboratory: "PTB", method: "NMR", value: 46499.14, expanded_uncertainty: 1.4,
      coverage_factor: 1, is_reference: true, note: "",
    });
  });

  it("sends our run without a value, and text that is no number as typed", () => {
    const body = entryBody({ ...emptyEntryForm, measurand: "X", laboratory: "us", method: "m", runId: "12", expandedUncertainty: "abc" });
    expect(body.run_id).toBe(12);
    expect(body.value).toBeUndefined();
    expect(body.coverage_factor).toBe(2);
    expect(body.expanded_uncertainty).toBe("abc");
  });

  it("trims the comparison's fields", () => {
    expect(comparisonBody({ title: " T ", quantity: "coil constant", unit: " nT/A", description: "" })).toEqual({
      title: "T", quantity: "coil constant", unit: "nT/A", description: "",
    });
  });
});
