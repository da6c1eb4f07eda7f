/**
 * A verification answer (GET /verify/{number}, POST /verify) as the public page says it: the
 * tone of the box and its headline, the file names. Pure.
 */
import type { Verification } from "./queries";

export type Tone = "valid" | "amended" | "revoked" | "unknown";

export const FILE_NAMES: Record<string, string> = {
  pdf: "PDF",
  dcc_xml: "DCC XML",
  json_document: "JSON",
};

export const fileName = (file: string | null | undefined): string => (file ? (FILE_NAMES[file] ?? file) : "");

export interface Verdict {
  tone: Tone;
  headline: string;
}

/**
 * The headline of the box: "Valid", "Amended, replaced by GL-2026-000012", "Revoked", or —
 * nothing found — "Not issued by this laboratory" (a file) / "No such certificate" (a number).
 * The server's message says the rest.
 */
export function verdictOf(v: Verification): Verdict {
  if (!v.found || !v.status) {
    return {
      tone: "unknown",
      headline: v.uploaded_sha256 ? "Not issued by this laboratory" : "No such certificate",
    };
  }
  if (v.status === "valid") return { tone: "valid", headline: "Valid" };
  if (v.status === "amended") {
    return { tone: "amended", headline: `Amended${v.replaced_by_number ? `, replaced by ${v.replaced_by_number}` : ""}` };
  }
  return { tone: "revoked", headline: "Revoked" };
}

/** The verify page's address for a number: /verify?number=GL-2026-000001. */
export const verifyHref = (number: string): string => `/verify?number=${encodeURIComponent(number)}`;
