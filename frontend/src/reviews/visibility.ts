/**
 * What the run page offers whom (backend reviews/router.py and certificates/router.py; the
 * server decides, these only keep buttons away from people who would get a 403). Pure.
 */
import { canOperate, canReview, canSign } from "../auth/roles";
import type { RunState } from "../runs/states";

type CertificateStatus = "valid" | "amended" | "revoked";

export interface ReviewActions {
  /** "Submit for review": a solved run, admin or technician */
  submit: boolean;
  /** "Approve" and "Return": a submitted run, admin, reviewer or signer */
  decide: boolean;
}

export function reviewActions(role: string | undefined, state: RunState): ReviewActions {
  return {
    submit: state === "solved" && canOperate(role),
    decide: state === "submitted" && canReview(role),
  };
}

/** The run page has a review panel from the moment the run is solved. */
export const hasReview = (state: RunState): boolean =>
  state === "solved" || state === "submitted" || state === "approved";

export interface CertificateActions {
  /** the issue form: an approved run without a certificate, admin or signer */
  issue: boolean;
  /** the amend and revoke forms: the certificate in force, still valid, admin or signer */
  amend: boolean;
  revoke: boolean;
}

export function certificateActions(
  role: string | undefined,
  state: RunState,
  certificate: { status: CertificateStatus } | null | undefined,
): CertificateActions {
  const signer = canSign(role);
  const valid = certificate?.status === "valid";
  return {
    issue: signer && state === "approved" && !certificate,
    amend: signer && valid,
    revoke: signer && valid,
  };
}

/** What the certificate panel says instead of the issue form. */
export function issueHint(role: string | undefined, state: RunState): string | null {
  if (state === "solved") return "A certificate is issued once the run has been submitted for review and approved.";
  if (state === "submitted") return "A certificate is issued once a reviewer has approved the run.";
  if (state === "approved" && !canSign(role)) return "The run is approved: a signer issues its certificate.";
  return null;
}
