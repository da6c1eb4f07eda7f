import { describe, expect, it } from "vitest";

import {
  contributionBars,
  describeSource,
  describeUncertainty,
  formatSignificant,
  isTypeA,
  rowOfText,
  rowTextOf,
  solvedBudgetSummary,
  standardUncertaintyOf,
} from "./budgetRows";

const row = (extra: object) => ({
  key: "magnetometer",
  quantity: "Magnetometer accuracy",
  symbol: "δB",
  unit: "nT",
  distribution: "rectangular",
  source: "instrument:overhauser",
  note: "GSM-19 SIM-19001 accuracy ±0.1 nT",
  ...extra,
});

describe("budget rows", () => {
  it("tells the standard uncertainty of each way of stating one", () => {
    expect(standardUncertaintyOf(row({ half_width: Math.sqrt(3) }))).toBeCloseTo(1, 12);
    expect(standardUncertaintyOf(row({ distribution: "triangular", half_width: Math.sqrt(6) }))).toBeCloseTo(1, 12);
    expect(standardUncertaintyOf(row({ distribution: "arcsine", half_width: 2 }))).toBeCloseTo(Math.SQRT2, 12);
    expect(standardUncertaintyOf(row({ distribution: "normal", standard_uncertainty: 0.05 }))).toBe(0.05);
    expect(standardUncertaintyOf(row({ distribution: "normal", expanded_uncertainty: 0.3, coverage_factor: 3 }))).toBeCloseTo(0.1, 12);
    expect(standardUncertaintyOf(row({}))).toBeNull();
  });

  it("describes the uncertainty and the source", () => {
    expect(describeUncertainty(row({ half_width: 0.1 }))).toBe("a = 0.1 nT, rectangular");
    expect(describeUncertainty(row({ distribution: "normal", expanded_uncertainty: 0.2, coverage_factor: 2 }))).toBe(
      "U = 0.2 nT (k = 2), normal",
    );
    expect(describeSource("certificate:current_source")).toBe("certificate: current source");
    expect(describeSource("site")).toBe("site");
  });

  it("round-trips a row through the editor, keeping fields it does not show", () => {
    const original = { ...row({ half_width: 0.1 }), sensitivity_hint: "1" };
    expect(rowOfText(rowTextOf(original))).toEqual(original);
    expect(rowOfText(rowTextOf(original), { enteredWhenChanged: true }).source).toBe("instrument:overhauser");
  });

  it("sends only the spec chosen; a changed run-budget row becomes entered", () => {
    const text = { ...rowTextOf(row({ half_width: 0.1 })), spec: "expanded_uncertainty" as const, amount: "0.3", coverageFactor: "2" };
    const sent = rowOfText(text, { enteredWhenChanged: true });
    expect(sent).toMatchObject({ expanded_uncertainty: 0.3, coverage_factor: 2, source: "entered" });
    expect("half_width" in sent).toBe(false);
    const blank = rowOfText({ ...rowTextOf(row({ half_width: 0.1 })), amount: " " });
    expect(blank.half_width).toBeNull();
  });

  it("keeps an accuracy specification unless another way is chosen", () => {
    const accuracy = [{ kind: "absolute" as const, value: 0.1, unit: "nT", distribution: "rectangular" as const }];
    const original = row({ accuracy });
    const text = rowTextOf(original);
    expect(text.spec).toBe("accuracy");
    expect(describeUncertainty(original)).toBe("accuracy ±0.1 nT (at the run's readings)");
    expect(rowOfText(text, { enteredWhenChanged: true })).toEqual(original);
    const replaced = rowOfText({ ...text, spec: "half_width", amount: "0.2" }, { enteredWhenChanged: true });
    expect(replaced).toMatchObject({ half_width: 0.2, source: "entered" });
    expect("accuracy" in replaced).toBe(false);
  });

  it("sends a row's estimate and leaves the type A row as the solve has it", () => {
    const shunt = row({ key: "shunt", unit: "Ω", value: 1.000012, standard_uncertainty: 1e-6, source: "certificate:shunt" });
    expect(rowOfText({ ...rowTextOf(shunt), value: "1.00002" })).toMatchObject({ value: 1.00002, standard_uncertainty: 1e-6 });
    const typeA = row({ key: "repeatability", distribution: "normal", source: "type A (solve)" });
    expect(isTypeA(typeA)).toBe(true);
    expect(describeUncertainty(typeA)).toBe("type A, computed by the solve");
    expect(rowOfText({ ...rowTextOf(typeA), amount: "3" })).toBe(typeA);
  });
});

describe("contribution bars", () => {
  it("takes the shares as fractions or percent", () => {
    const budget = {
      rows: [
        { key: "a", quantity: "Repeatability", symbol: "s", contribution: 0.3, share: 0.9 },
        { key: "b", quantity: "Current", contribution: 0.1, share: 0.1 },
      ],
    };
    expect(contributionBars(budget).map((b) => [b.key, b.label, b.sharePct])).toEqual([
      ["a", "Repeatability (s)", 90],
      ["b", "Current", 10],
    ]);
    expect(contributionBars([{ key: "a", share: 75 }, { key: "b", share: 25 }]).map((b) => b.sharePct)).toEqual([75, 25]);
  });

  it("derives the shares from the contributions when none are given", () => {
    const bars = contributionBars([{ key: "a", contribution: 3 }, { key: "b", contribution: 4 }]);
    expect(bars.map((b) => b.sharePct)).toEqual([36, 64]);
    expect(contributionBars(null)).toEqual([]);
  });
});

describe("formatSignificant", () => {
  it("rounds to significant digits", () => {
    expect(formatSignificant(0.05773503)).toBe("0.05774");
    expect(formatSignificant(1.154701)).toBe("1.155");
    expect(formatSignificant(2e-6)).toBe("0.000002");
    expect(formatSignificant(2e-7)).toBe("2.000e-7");
    expect(formatSignificant(Number.NaN)).toBe("—");
  });
});

describe("solvedBudgetSummary", () => {
  it("reads what the solve says of its budget", () => {
    expect(
      solvedBudgetSummary({ version: 2, combined_standard_uncertainty: 8.8, effective_degrees_of_freedom: 1e6, coverage_factor_95: 1.96, rows: [] }),
    ).toEqual({ version: 2, model: null, combinedU: 8.8, effectiveDof: 1e6, k: 1.96, expandedU: null });
    expect(solvedBudgetSummary(undefined)).toBeNull();
  });
});
