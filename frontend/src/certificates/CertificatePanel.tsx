import { useMutation, useQueryClient } from "@tanstack/react-query";

import type { Schemas } from "../api/client";
import { formatUtc } from "../format/quantity";
import { ErrorMessage } from "../layout/ErrorMessage";
import { runKeys } from "../runs/queries";
import { saveBlob } from "./download";
import { type Certificate, fetchCertificatePdf, issueCertificateMutation } from "./queries";

export function CertificatePanel({ run }: { run: Schemas["RunRead"] }) {
  const queryClient = useQueryClient();
  const issue = useMutation({
    ...issueCertificateMutation(),
    onSuccess: (certificate) => {
      queryClient.setQueryData(runKeys.detail(run.id), { ...run, certificate });
      void queryClient.invalidateQueries({ queryKey: runKeys.detail(run.id) });
    },
  });
  const download = useMutation({
    mutationFn: async (certificate: Certificate) =>
      saveBlob(await fetchCertificatePdf(certificate.id), `${certificate.number}.pdf`),
  });
  const certificate = run.certificate;

  return (
    <section aria-labelledby="certificate-heading" className="card">
      <h2 id="certificate-heading">Certificate</h2>
      {!certificate && (
        <>
          <p className="muted">
            Issuing makes the calibration certificate (PDF) of this result. An issued certificate
            is never changed; issuing again returns the same certificate.
          </p>
          <ErrorMessage error={issue.error} title="The certificate was not issued" />
          <button type="button" onClick={() => issue.mutate(run.id)} disabled={issue.isPending}>
            {issue.isPending ? "Issuing…" : "Issue certificate"}
          </button>
        </>
      )}
      {certificate && (
        <>
          <dl className="facts">
            <dt>Number</dt>
            <dd>{certificate.number}</dd>
            <dt>Issued</dt>
            <dd>{formatUtc(certificate.issued_at)}</dd>
            <dt>SHA-256 of the PDF</dt>
            <dd>
              <code className="hash">{certificate.sha256}</code>
            </dd>
          </dl>
          <ErrorMessage error={download.error} title="The PDF could not be downloaded" />
          <button
            type="button"
            onClick={() => download.mutate(certificate)}
            disabled={download.isPending}
          >
            Download certificate PDF
          </button>
        </>
      )}
    </section>
  );
}
