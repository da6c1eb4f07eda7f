import { mutationOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type Certificate = Schemas["CertificateRead"];

/** Issue the certificate of a solved run; asking again returns the one already issued. */
export const issueCertificateMutation = () =>
  mutationOptions({
    mutationFn: async (runId: number) =>
      unwrap(
        await api.POST("/api/v1/runs/{run_id}/certificate", { params: { path: { run_id: runId } } }),
      ),
  });

/** The PDF as a Blob, fetched with the bearer token (a plain link could not send it). */
export async function fetchCertificatePdf(id: number): Promise<Blob> {
  return unwrap(
    await api.GET("/api/v1/certificates/{certificate_id}/pdf", {
      params: { path: { certificate_id: id } },
      parseAs: "blob",
    }),
  );
}
