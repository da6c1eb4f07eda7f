import { describe, expect, it } from "vitest";

import {
  editWarning,
  isUnchangedEdit,
  mintableRoles,
  roleWithin,
  savedMessage,
  tokenCreateBody,
  tokenState,
  type User,
  userCreateBody,
  userPatchBody,
} from "./accounts";

const user: User = {
  id: 7,
  email: "ada@lab.example",
  role: "technician",
  is_active: true,
  created_at: "2026-12-14T10:00:00Z",
  version: 3,
};

describe("roles of API tokens", () => {
  it("orders admin above every role and auditor below every role", () => {
    expect(roleWithin("signer", "admin")).toBe(true);
    expect(roleWithin("auditor", "technician")).toBe(true);
    expect(roleWithin("technician", "technician")).toBe(true);
    expect(roleWithin("reviewer", "technician")).toBe(false);
    expect(roleWithin("admin", "signer")).toBe(false);
  });

  it("lets a user mint at most their own role, an admin any, an auditor none", () => {
    expect(mintableRoles("admin")).toEqual(["admin", "technician", "reviewer", "signer", "auditor"]);
    expect(mintableRoles("technician")).toEqual(["technician", "auditor"]);
    expect(mintableRoles("signer")).toEqual(["signer", "auditor"]);
    expect(mintableRoles("auditor")).toEqual([]);
    expect(mintableRoles(undefined)).toEqual([]);
    expect(mintableRoles("boss")).toEqual([]);
  });
});

describe("request bodies", () => {
  it("trims the email of a new user and keeps the password as typed", () => {
    expect(userCreateBody({ email: "  ada@lab.example ", role: "signer", password: " pass phrase " })).toEqual({
      email: "ada@lab.example",
      role: "signer",
      password: " pass phrase ",
    });
  });

  it("sends the version read and only what changed", () => {
    expect(userPatchBody({ role: "technician", isActive: true }, user)).toEqual({ version: 3 });
    expect(isUnchangedEdit(userPatchBody({ role: "technician", isActive: true }, user))).toBe(true);
    expect(userPatchBody({ role: "reviewer", isActive: true }, user)).toEqual({ version: 3, role: "reviewer" });
    expect(userPatchBody({ role: "technician", isActive: false }, user)).toEqual({ version: 3, is_active: false });
    expect(isUnchangedEdit({ version: 3, is_active: false })).toBe(false);
  });

  it("leaves the token's role to the server when none is chosen", () => {
    expect(tokenCreateBody({ name: " nightly export ", role: "", expiresInDays: 30 })).toEqual({
      name: "nightly export",
      expires_in_days: 30,
    });
    expect(tokenCreateBody({ name: "x", role: "auditor", expiresInDays: 90 })).toEqual({
      name: "x",
      expires_in_days: 90,
      role: "auditor",
    });
  });
});

describe("what the admin is told", () => {
  it("warns before a deactivation or a role that revokes tokens", () => {
    expect(editWarning({ role: "technician", isActive: false }, user)).toMatch(/logs the user out at once/);
    expect(editWarning({ role: "reviewer", isActive: true }, user)).toMatch(/above reviewer will be revoked/);
    expect(editWarning({ role: "admin", isActive: true }, user)).toBeNull(); // a promotion
    expect(editWarning({ role: "technician", isActive: true }, user)).toBeNull();
    expect(editWarning({ role: "technician", isActive: true }, { ...user, is_active: false })).toBeNull();
  });

  it("counts the tokens a role change revoked", () => {
    expect(savedMessage([])).toBe("Saved.");
    expect(savedMessage([4])).toBe("Saved. 1 API token above the new role was revoked.");
    expect(savedMessage([4, 9])).toBe("Saved. 2 API tokens above the new role were revoked.");
  });
});

describe("tokenState", () => {
  const now = Date.parse("2026-12-14T12:00:00Z");
  it("is revoked before expired, expired at its expiry", () => {
    expect(tokenState({ revoked_at: null, expires_at: "2027-01-01T00:00:00Z" }, now)).toBe("active");
    expect(tokenState({ revoked_at: null, expires_at: "2026-12-14T12:00:00Z" }, now)).toBe("expired");
    expect(tokenState({ revoked_at: "2026-12-01T00:00:00Z", expires_at: "2026-12-02T00:00:00Z" }, now)).toBe("revoked");
  });
});
