import { describe, expect, it } from "vitest";

import { plotlyUtc } from "./time";

describe("plotlyUtc", () => {
  it("writes the UTC wall time without a zone, whatever the browser's zone", () => {
    expect(plotlyUtc(Date.UTC(2026, 11, 13, 23, 59, 59, 250))).toBe("2026-12-13 23:59:59.250");
    expect(plotlyUtc(0)).toBe("1970-01-01 00:00:00.000");
  });
});
