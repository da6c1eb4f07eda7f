import { describe, expect, it } from "vitest";

import { certificateBody, defaultDueDate, newCertificateForm } from "./certificateForm";

describe("certificate form → request body", () => {
  it("converts the values and leaves a blank due date to the server", () => {
    const form = {
      ...newCertificateForm(),
      issuer: " PTB ",
      number: " 2026-0042 ",
      calibrationDate: "2026-01-15",
      values: [{ quantity: "DC voltage 10 V", value: "10.000012", unit: "V", expandedUncertainty: "0.000004", coverageFactor: "2" }],
    };
    expect(certificateBody(form)).toEqual({
      issuer: "PTB",
      certificate_number: "2026-0042",
      calibration_date: "2026-01-15",
      due_date: null,
      values: [{ quantity: "DC voltage 10 V", value: 10.000012, unit: "V", expanded_uncertainty: 0.000004, coverage_factor: 2 }],
    });
    expect(certificateBody({ ...form, dueDate: "2027-01-15", values: [] })).toMatchObject({ due_date: "2027-01-15", values: [] });
  });

  it("tells the due date the server will derive", () => {
    expect(defaultDueDate("2026-01-15", 365)).toBe("2027-01-15");
    expect(defaultDueDate("", 365)).toBeNull();
    expect(defaultDueDate("2026-01-15", null)).toBeNull();
  });
});
