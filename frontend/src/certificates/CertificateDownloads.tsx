/**
 * The certificate's three files (PDF, DCC XML, JSON), each fetched with the bearer token and
 * saved under the name the server gives it. A rendering the certificate does not have (issued
 * before DCC and JSON existed) is a disabled button.
 */
import { useMutation } from "@tanstack/react-query";

import { ErrorMessage } from "../layout/ErrorMessage";
import { saveBlob } from "./download";
import { type Certificate, fetchCertificateFile, type Rendering, renderingFilename } from "./queries";

const RENDERINGS: { rendering: Rendering; label: string; has: (c: Certificate) => boolean }[] = [
  { rendering: "pdf", label: "PDF", has: () => true },
  { rendering: "dcc.xml", label: "DCC XML", has: (c) => c.dcc_sha256 !== null },
  { rendering: "json", label: "JSON", has: (c) => c.json_sha256 !== null },
];

/**
 * `compact`: buttons "PDF", "DCC XML", "JSON" named "Download PDF of GL-…" (table rows);
 * otherwise "Download certificate PDF", "Download DCC XML", "Download JSON".
 */
export function CertificateDownloads({ certificate, compact = false }: { certificate: Certificate; compact?: boolean }) {
  const download = useMutation({
    mutationFn: async (rendering: Rendering) =>
      saveBlob(await fetchCertificateFile(certificate.id, rendering), renderingFilename(certificate.number, rendering)),
  });
  return (
    <>
      <div className="actions">
        {RENDERINGS.map(({ rendering, label, has }) => (
          <button
            key={rendering}
            type="button"
            className={compact ? "secondary small" : rendering === "pdf" ? undefined : "secondary"}
            aria-label={compact ? `Download ${label} of ${certificate.number}` : undefined}
            disabled={download.isPending || !has(certificate)}
            onClick={() => download.mutate(rendering)}
          >
            {compact ? label : rendering === "pdf" ? "Download certificate PDF" : `Download ${label}`}
          </button>
        ))}
      </div>
      <ErrorMessage error={download.error} title="The file could not be downloaded" />
    </>
  );
}
