import { describe, expect, it } from "vitest";

import { certificateActions, hasReview, issueHint, reviewActions } from "./visibility";

describe("review actions", () => {
  it("offers submitting a solved run to technicians and admins only", () => {
    expect(reviewActions("technician", "solved")).toEqual({ submit: true, decide: false });
    expect(reviewActions("admin", "solved").submit).toBe(true);
    for (const role of ["reviewer", "signer", "auditor", undefined]) {
      expect(reviewActions(role, "solved").submit).toBe(false);
    }
  });

  it("offers approving and returning a submitted run to reviewers, signers and admins", () => {
    for (const role of ["reviewer", "signer", "admin"]) {
      expect(reviewActions(role, "submitted")).toEqual({ submit: false, decide: true });
    }
    expect(reviewActions("technician", "submitted").decide).toBe(false);
    expect(reviewActions("auditor", "submitted").decide).toBe(false);
  });

  it("offers nothing once approved, or before the run is solved", () => {
    for (const state of ["approved", "running", "solving", "failed"] as const) {
      expect(reviewActions("admin", state)).toEqual({ submit: false, decide: false });
    }
    expect(hasReview("solved")).toBe(true);
    expect(hasReview("submitted")).toBe(true);
    expect(hasReview("approved")).toBe(true);
    expect(hasReview("running")).toBe(false);
  });
});

describe("certificate actions", () => {
  it("lets signers and admins issue only for an approved run without a certificate", () => {
    expect(certificateActions("signer", "approved", null).issue).toBe(true);
    expect(certificateActions("admin", "approved", undefined).issue).toBe(true);
    expect(certificateActions("signer", "submitted", null).issue).toBe(false);
    expect(certificateActions("signer", "solved", null).issue).toBe(false);
    expect(certificateActions("reviewer", "approved", null).issue).toBe(false);
    expect(certificateActions("technician", "approved", null).issue).toBe(false);
    expect(certificateActions("signer", "approved", { status: "valid" }).issue).toBe(false);
  });

  it("lets signers amend and revoke a valid certificate only", () => {
    expect(certificateActions("signer", "approved", { status: "valid" })).toEqual({ issue: false, amend: true, revoke: true });
    expect(certificateActions("signer", "approved", { status: "revoked" })).toEqual({ issue: false, amend: false, revoke: false });
    expect(certificateActions("signer", "approved", { status: "amended" }).amend).toBe(false);
    expect(certificateActions("auditor", "approved", { status: "valid" }).revoke).toBe(false);
  });

  it("says why there is no issue form", () => {
    expect(issueHint("signer", "solved")).toMatch(/submitted for review and approved/);
    expect(issueHint("signer", "submitted")).toMatch(/reviewer has approved/);
    expect(issueHint("technician", "approved")).toMatch(/a signer issues/);
    expect(issueHint("signer", "approved")).toBeNull();
  });
});
