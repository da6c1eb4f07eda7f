/** Who may do what (backend deps.py): operators write lab records, reviewers approve. */

/** admin, technician: runs, sites, coil systems, budgets of runs. */
export const OPERATORS: ReadonlySet<string> = new Set(["admin", "technician"]);
/** admin, reviewer, signer: approval acts (parameter sets, budget templates). */
export const REVIEWERS: ReadonlySet<string> = new Set(["admin", "reviewer", "signer"]);

/** admin, signer: issue, amend and revoke certificates. */
export const SIGNERS: ReadonlySet<string> = new Set(["admin", "signer"]);

export const canOperate = (role: string | undefined): boolean => role !== undefined && OPERATORS.has(role);
export const canSign = (role: string | undefined): boolean => role !== undefined && SIGNERS.has(role);
export const canReview = (role: string | undefined): boolean => role !== undefined && REVIEWERS.has(role);

/** admin only: create users, change their roles, deactivate them. */
export const canManageUsers = (role: string | undefined): boolean => role === "admin";
/** admin, and auditor read-only: the list of users (the audit trail names them). */
export const canReadUsers = (role: string | undefined): boolean => role === "admin" || role === "auditor";
/** Every role but auditor (read-only) writes, e.g. creates its own API tokens. */
export const canWrite = (role: string | undefined): boolean => role !== undefined && role !== "auditor";
