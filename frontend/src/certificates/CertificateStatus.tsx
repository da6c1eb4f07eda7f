import type { CertificateStatus } from "./queries";

export const statusText: Record<CertificateStatus, string> = {
  valid: "valid",
  amended: "amended",
  revoked: "revoked",
};

/** "valid" (green), "amended" (amber), "revoked" (red). */
export function CertificateStatusBadge({ status }: { status: CertificateStatus }) {
  return <span className={`badge certificate-${status}`}>{statusText[status]}</span>;
}
