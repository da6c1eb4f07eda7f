import { describe, expect, it } from "vitest";

import { isUsable, toggled } from "./usable";

describe("isUsable", () => {
  it("admits an active instrument in calibration or due soon, and nothing else", () => {
    expect(isUsable({ status: "active", calibration_state: "in_calibration" })).toBe(true);
    expect(isUsable({ status: "active", calibration_state: "due_soon" })).toBe(true);
    expect(isUsable({ status: "active", calibration_state: "overdue" })).toBe(false);
    expect(isUsable({ status: "active", calibration_state: "no_due_date" })).toBe(false);
    expect(isUsable({ status: "sent_for_calibration", calibration_state: "not_active" })).toBe(false);
  });
});

describe("toggled", () => {
  it("adds or removes one id", () => {
    expect(toggled([], 3)).toEqual([3]);
    expect(toggled([3, 5], 3)).toEqual([5]);
    expect(toggled([5], 3)).toEqual([5, 3]);
  });
});
