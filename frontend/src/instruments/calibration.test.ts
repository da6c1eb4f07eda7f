import { describe, expect, it } from "vitest";

import { addDays, calibrationBadge, classifyCalibration, describeDays, describeDue } from "./calibration";

describe("classifyCalibration", () => {
  it("follows the days until the due date for an active instrument", () => {
    expect(classifyCalibration("active", -1)).toBe("overdue");
    expect(classifyCalibration("active", 0)).toBe("due_soon"); // usable through its due day
    expect(classifyCalibration("active", 30)).toBe("due_soon");
    expect(classifyCalibration("active", 31)).toBe("in_calibration");
    expect(classifyCalibration("active", null)).toBe("no_due_date");
  });

  it("puts any other status before the dates", () => {
    expect(classifyCalibration("sent_for_calibration", -100)).toBe("not_active");
    expect(classifyCalibration("retired", 200)).toBe("not_active");
    expect(classifyCalibration("out_of_service", null)).toBe("not_active");
  });
});

describe("calibrationBadge", () => {
  it("says how late or how soon, in the tone of the state", () => {
    expect(calibrationBadge("active", -1)).toEqual({ state: "overdue", tone: "alert", label: "Overdue by 1 day" });
    expect(calibrationBadge("active", -12).label).toBe("Overdue by 12 days");
    expect(calibrationBadge("active", 0)).toEqual({ state: "due_soon", tone: "warning", label: "Due today" });
    expect(calibrationBadge("active", 10).label).toBe("Due in 10 days");
    expect(calibrationBadge("active", 1).label).toBe("Due in 1 day");
    expect(calibrationBadge("active", 200)).toEqual({ state: "in_calibration", tone: "ok", label: "In calibration" });
    expect(calibrationBadge("active", null)).toEqual({ state: "no_due_date", tone: "neutral", label: "No due date" });
    expect(calibrationBadge("sent_for_calibration", 5).label).toBe("Not active (sent for calibration)");
  });

  it("takes the server's state when it gives one", () => {
    expect(calibrationBadge("active", 40, "due_soon").tone).toBe("warning");
    expect(calibrationBadge("active", null, "overdue").label).toBe("Overdue");
  });
});

describe("describeDays", () => {
  it("reads naturally", () => {
    expect(describeDays(0)).toBe("today");
    expect(describeDays(1)).toBe("in 1 day");
    expect(describeDays(10)).toBe("in 10 days");
    expect(describeDays(-1)).toBe("1 day ago");
    expect(describeDays(-3)).toBe("3 days ago");
    expect(describeDue(-1)).toBe("1 day overdue");
    expect(describeDue(-3)).toBe("3 days overdue");
    expect(describeDue(0)).toBe("today");
    expect(describeDue(10)).toBe("in 10 days");
  });
});

describe("addDays", () => {
  it("adds calendar days in UTC, across months and leap days", () => {
    expect(addDays("2026-01-31", 30)).toBe("2026-03-02");
    expect(addDays("2024-02-28", 1)).toBe("2024-02-29");
    expect(addDays("2025-03-01", 365)).toBe("2026-03-01");
    expect(addDays("not a date", 1)).toBe("");
  });
});
