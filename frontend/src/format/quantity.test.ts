import { describe, expect, it } from "vitest";

import {
  decimalsFor,
  formatDuration,
  formatPlain,
  formatQuantity,
  formatResult,
  formatResultShort,
  formatUtc,
  parseUtc,
} from "./quantity";

describe("decimalsFor", () => {
  it("gives two significant digits of the uncertainty", () => {
    expect(decimalsFor(0.12)).toBe(2);
    expect(decimalsFor(0.095)).toBe(3);
    expect(decimalsFor(1.4)).toBe(1);
    expect(decimalsFor(12)).toBe(0);
    expect(decimalsFor(340)).toBe(0);
  });

  it("falls back to two decimals without a usable uncertainty", () => {
    expect(decimalsFor(0)).toBe(2);
    expect(decimalsFor(Number.NaN)).toBe(2);
  });
});

describe("formatResult", () => {
  const result = {
    quantity: "coil constant",
    unit: "nT/A",
    value: 46498.1634,
    standard_uncertainty: 0.1204,
    coverage_factor: 2,
    expanded_uncertainty: 0.2408,
    details: { n: 20 },
  };

  it("shows value, u, U and n with units, rounded to the uncertainty", () => {
    expect(formatResult(result)).toBe(
      "Coil constant: 46498.16 nT/A, u = 0.12 nT/A, U (k=2) = 0.24 nT/A, n = 20",
    );
  });

  it("rounds value and U at U's place when u and U need different decimals", () => {
    const close = {
      ...result,
      value: 46498.0649,
      standard_uncertainty: 0.0451,
      coverage_factor: 2.09,
      expanded_uncertainty: 0.0943,
    };
    expect(formatResult(close)).toBe(
      "Coil constant: 46498.065 nT/A, u = 0.045 nT/A, U (k=2.09) = 0.094 nT/A, n = 20",
    );
    const wider = { ...close, standard_uncertainty: 0.0604, expanded_uncertainty: 0.1262 };
    expect(formatResult(wider)).toBe(
      "Coil constant: 46498.06 nT/A, u = 0.060 nT/A, U (k=2.09) = 0.13 nT/A, n = 20",
    );
  });

  it("has a short form with U for lists", () => {
    expect(formatResultShort(result)).toBe("46498.16 ± 0.24 nT/A (k=2)");
  });

  it("leaves n out when the details do not carry it", () => {
    expect(formatResult({ ...result, details: {} })).toBe(
      "Coil constant: 46498.16 nT/A, u = 0.12 nT/A, U (k=2) = 0.24 nT/A",
    );
  });
});

describe("formatting helpers", () => {
  it("always shows the unit", () => {
    expect(formatQuantity(0.95, "A", 2)).toBe("0.95 A");
    expect(formatQuantity(Number.NaN, "nT", 1)).toBe("— nT");
  });

  it("drops trailing zeros of plain numbers", () => {
    expect(formatPlain(2)).toBe("2");
    expect(formatPlain(0.950001)).toBe("0.95");
  });

  it("reads timestamps without a zone as UTC", () => {
    expect(parseUtc("2026-03-14T09:26:53.5")).toBe(Date.UTC(2026, 2, 14, 9, 26, 53, 500));
    expect(parseUtc("2026-03-14T09:26:53+01:00")).toBe(Date.UTC(2026, 2, 14, 8, 26, 53));
    expect(formatUtc("2026-03-14T09:26:53.123456Z")).toBe("2026-03-14 09:26:53 UTC");
    expect(formatUtc(null)).toBe("—");
  });

  it("formats durations", () => {
    expect(formatDuration(1220)).toBe("20 min 20 s");
    expect(formatDuration(45)).toBe("45 s");
    expect(formatDuration(3720)).toBe("1 h 2 min");
  });
});
