import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type Certificate = Schemas["CertificateRead"];

export type CertificateStatus = Certificate["status"];
export type CertificateRequest = Schemas["CertificateRequest"];
export type AmendmentRequest = Schemas["AmendmentRequest"];
export type Verification = Schemas["Verification"];
export type Procedure = Schemas["Procedure"];
/** The three renderings of a certificate, as the download route names them. */
export type Rendering = "pdf" | "dcc.xml" | "json";

export const CERTIFICATE_STATUSES: readonly CertificateStatus[] = ["valid", "amended", "revoked"];

export const certificateKeys = {
  all: ["certificates"] as const,
  list: (filters: CertificateFilters, limit: number, offset: number) =>
    ["certificates", "list", { ...given(filters), limit, offset }] as const,
  verify: (number: string) => ["verify", number] as const,
};

/** The portal's filters (GET /api/v1/certificates); blank ones are left out of the query. */
export interface CertificateFilters {
  q?: string;
  status?: CertificateStatus | "";
  procedure?: Procedure | "";
  /** ISO 8601 with Z */
  issued_from?: string;
  issued_to?: string;
}

const given = (filters: CertificateFilters) =>
  Object.fromEntries(Object.entries(filters).filter(([, v]) => v !== undefined && v !== "")) as {
    q?: string;
    status?: CertificateStatus;
    procedure?: Procedure;
    issued_from?: string;
    issued_to?: string;
  };

/** Issued certificates, newest first. */
export const certificateListQuery = (filters: CertificateFilters = {}, limit = 50, offset = 0) =>
  queryOptions({
    queryKey: certificateKeys.list(filters, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/certificates", {
          params: { query: { ...given(filters), limit, offset } },
          signal,
        }),
      ),
  });

/**
 * Issue the certificate of an approved run (admin, signer), with the customer and item when
 * given; asking again returns the one already issued.
 */
export const issueCertificateMutation = () =>
  mutationOptions({
    mutationFn: async ({ runId, body }: { runId: number; body?: CertificateRequest }) =>
      unwrap(
        await api.POST("/api/v1/runs/{run_id}/certificate", {
          params: { path: { run_id: runId } },
          ...(body ? { body } : {}),
        }),
      ),
  });

/** A new certificate replacing a valid one, which becomes "amended" (409 if it is not valid). */
export const amendCertificateMutation = () =>
  mutationOptions({
    mutationFn: async ({ id, body }: { id: number; body: AmendmentRequest }) =>
      unwrap(
        await api.POST("/api/v1/certificates/{certificate_id}/amend", {
          params: { path: { certificate_id: id } },
          body,
        }),
      ),
  });

export const revokeCertificateMutation = () =>
  mutationOptions({
    mutationFn: async ({ id, reason }: { id: number; reason: string }) =>
      unwrap(
        await api.POST("/api/v1/certificates/{certificate_id}/revoke", {
          params: { path: { certificate_id: id } },
          body: { reason },
        }),
      ),
  });

/** One rendering as a Blob, fetched with the bearer token (a plain link could not send it). */
export async function fetchCertificateFile(id: number, rendering: Rendering): Promise<Blob> {
  return unwrap(
    await api.GET("/api/v1/certificates/{certificate_id}/{rendering}", {
      params: { path: { certificate_id: id, rendering } },
      parseAs: "blob",
    }),
  ) as Blob;
}

export const fetchCertificatePdf = (id: number): Promise<Blob> => fetchCertificateFile(id, "pdf");

/** The file name the server gives a rendering: GL-2026-0001.pdf, .dcc.xml, .json. */
export const renderingFilename = (number: string, rendering: Rendering): string => `${number}.${rendering}`;

// -- public verification: no login ---------------------------------------------------------

/** What the laboratory's records say about a certificate number (no login). */
export const verifyNumberQuery = (number: string) =>
  queryOptions({
    queryKey: certificateKeys.verify(number),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/verify/{number}", { params: { path: { number } }, signal })),
    enabled: number.trim() !== "",
    staleTime: 0,
  });

/** Whether an uploaded file is, byte for byte, one the laboratory issued (no login). */
export const verifyFileMutation = () =>
  mutationOptions({
    mutationFn: async (file: File) => {
      const form = new FormData();
      form.append("file", file);
      return unwrap(
        await api.POST("/api/v1/verify", {
          body: form as unknown as Schemas["Body_verify_file_api_v1_verify_post"],
        }),
      );
    },
  });

/** The laboratory's Ed25519 public key that verifies every certificate's signatures. */
export const publicKeyQuery = () =>
  queryOptions({
    queryKey: ["verify", "public-key"],
    queryFn: async ({ signal }) => unwrap(await api.GET("/api/v1/verify/public-key", { signal })),
    staleTime: Infinity,
  });
