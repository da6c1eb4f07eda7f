/**
 * Users and API tokens, as pure functions: the roles, which roles a token may have (the
 * backend's auth/service.py role_within), the bodies of the create and edit requests, and the
 * state of a token.
 */
import type { Schemas } from "../api/client";

export type Role = Schemas["Role"];
export type User = Schemas["UserRead"];
export type ApiToken = Schemas["ApiTokenRead"];

export const ROLES: readonly Role[] = ["admin", "technician", "reviewer", "signer", "auditor"];

export const roleName: Record<Role, string> = {
  admin: "Admin",
  technician: "Technician",
  reviewer: "Reviewer",
  signer: "Signer",
  auditor: "Auditor (read-only)",
};

export const isRole = (value: string | null | undefined): value is Role =>
  value !== null && value !== undefined && (ROLES as readonly string[]).includes(value);

/** Whether `role` grants no more than `limit`: admin > every role > auditor (role_within). */
export function roleWithin(role: Role, limit: Role): boolean {
  return limit === "admin" || role === limit || role === "auditor";
}

/** The roles a user of `role` may give an API token: at most their own; none for an auditor. */
export function mintableRoles(role: string | undefined): Role[] {
  if (!isRole(role) || role === "auditor") return [];
  return ROLES.filter((r) => roleWithin(r, role));
}

/** The password policy the server enforces (auth/policy.py), said as a hint. */
export const MIN_PASSWORD_LENGTH = 12;

export interface UserFormValues {
  email: string;
  role: Role;
  password: string;
}

export const emptyUserForm = (): UserFormValues => ({ email: "", role: "technician", password: "" });

/** The POST /users body: the email trimmed; the password as typed (the server checks both). */
export function userCreateBody(values: UserFormValues): Schemas["UserCreate"] {
  return { email: values.email.trim(), role: values.role, password: values.password };
}

export interface UserEditValues {
  role: Role;
  isActive: boolean;
}

export const userEditOf = (user: User): UserEditValues => ({ role: user.role, isActive: user.is_active });

/** The PATCH /users/{id} body: the version read and only what changed. */
export function userPatchBody(values: UserEditValues, user: User): Schemas["UserUpdate"] {
  return {
    version: user.version,
    ...(values.role !== user.role ? { role: values.role } : {}),
    ...(values.isActive !== user.is_active ? { is_active: values.isActive } : {}),
  };
}

export const isUnchangedEdit = (body: Schemas["UserUpdate"]): boolean =>
  body.role === undefined && body.is_active === undefined;

/** What the admin is told after saving, e.g. "Saved. 2 API tokens above the new role were revoked." */
export function savedMessage(revokedTokenIds: readonly number[]): string {
  const n = revokedTokenIds.length;
  if (n === 0) return "Saved.";
  return `Saved. ${n} API token${n === 1 ? "" : "s"} above the new role ${n === 1 ? "was" : "were"} revoked.`;
}

/** A warning before an edit takes effect, or null: what the user will lose at once. */
export function editWarning(values: UserEditValues, user: User): string | null {
  if (user.is_active && !values.isActive) {
    return "Deactivating logs the user out at once: their sessions and API tokens are refused.";
  }
  if (values.role !== user.role && !roleWithin(user.role, values.role)) {
    return `Their API tokens above ${roleName[values.role].toLowerCase()} will be revoked.`;
  }
  return null;
}

export type TokenState = "active" | "revoked" | "expired";

/** Revoked wins over expired: it is what someone did. */
export function tokenState(token: Pick<ApiToken, "revoked_at" | "expires_at">, nowMs: number): TokenState {
  if (token.revoked_at) return "revoked";
  return Date.parse(token.expires_at) <= nowMs ? "expired" : "active";
}

export const tokenStateName: Record<TokenState, string> = {
  active: "Active",
  revoked: "Revoked",
  expired: "Expired",
};

/** The lifetimes offered for a new token, in days (the server takes 1–366). */
export const TOKEN_LIFETIMES_DAYS: readonly number[] = [7, 30, 90, 180, 366];
export const DEFAULT_TOKEN_LIFETIME_DAYS = 90;

export interface TokenFormValues {
  name: string;
  role: Role | "";
  expiresInDays: number;
}

/** The POST /auth/tokens body; no role: the server gives the caller's own. */
export function tokenCreateBody(values: TokenFormValues): Schemas["ApiTokenCreate"] {
  return {
    name: values.name.trim(),
    expires_in_days: values.expiresInDays,
    ...(values.role ? { role: values.role } : {}),
  };
}

/** The header an automation client sends with the secret. */
export const authorizationHeader = (secret: string): string => `Authorization: Bearer ${secret}`;
