import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import type { paths } from "../api/schema";
import { unwrap } from "../api/errors";
import type { CalibrationState, InstrumentKind, InstrumentStatus } from "./calibration";

export type InstrumentDetail = Schemas["InstrumentDetail"];
export type InstrumentCertificate = Schemas["InstrumentCertificateRead"];
export type InstrumentCreate = Schemas["InstrumentBase"];
export type InstrumentUpdate = Schemas["InstrumentUpdate"];
export type CertificateCreate = Schemas["InstrumentCertificateCreate"];

/** The list's filters (GET /api/v1/instruments); blank ones are left out of the query. */
export interface InstrumentFilters {
  q?: string;
  kind?: InstrumentKind | "";
  status?: InstrumentStatus | "";
  calibration_state?: CalibrationState | "";
}

const given = (filters: InstrumentFilters) =>
  Object.fromEntries(Object.entries(filters).filter(([, v]) => v !== undefined && v !== "")) as {
    q?: string;
    kind?: InstrumentKind;
    status?: InstrumentStatus;
    calibration_state?: CalibrationState;
  };

export const instrumentKeys = {
  all: ["instruments"] as const,
  list: (filters: InstrumentFilters, limit: number, offset: number) =>
    ["instruments", "list", { ...given(filters), limit, offset }] as const,
  detail: (id: number) => ["instruments", "detail", id] as const,
  runs: (id: number, limit: number, offset: number) => ["instruments", "detail", id, "runs", { limit, offset }] as const,
};

export const instrumentListQuery = (filters: InstrumentFilters = {}, limit = 50, offset = 0) =>
  queryOptions({
    queryKey: instrumentKeys.list(filters, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/instruments", {
          params: { query: { ...given(filters), limit, offset } },
          signal,
        }),
      ),
  });

/** The instrument with its certificates received, newest calibration first. */
export const instrumentQuery = (id: number) =>
  queryOptions({
    queryKey: instrumentKeys.detail(id),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/instruments/{instrument_id}", {
          params: { path: { instrument_id: id } },
          signal,
        }),
      ),
  });

/** The runs that used the instrument, newest first (the impact review). */
export const instrumentRunsQuery = (id: number, limit = 20, offset = 0) =>
  queryOptions({
    queryKey: instrumentKeys.runs(id, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/instruments/{instrument_id}/runs", {
          params: { path: { instrument_id: id }, query: { limit, offset } },
          signal,
        }),
      ),
  });

export const createInstrumentMutation = () =>
  mutationOptions({
    mutationFn: async (body: InstrumentCreate) => unwrap(await api.POST("/api/v1/instruments", { body })),
  });

/** Change the status or the interval; `body.version` is the one read (stale → 409). */
export const updateInstrumentMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: InstrumentUpdate) =>
      unwrap(
        await api.PATCH("/api/v1/instruments/{instrument_id}", {
          params: { path: { instrument_id: id } },
          body,
        }),
      ),
  });

export const addCertificateMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: CertificateCreate) =>
      unwrap(
        await api.POST("/api/v1/instruments/{instrument_id}/certificates", {
          params: { path: { instrument_id: id } },
          body,
        }),
      ),
  });

const FILE_PATH = "/api/v1/instruments/{instrument_id}/certificates/{certificate_id}/file" as const;
type FileBody = NonNullable<paths[typeof FILE_PATH]["put"]["requestBody"]>["content"]["multipart/form-data"];

/**
 * Store the document of a certificate received (PUT …/file, multipart field `file`: a PDF or
 * XML). The middleware adds the bearer header and the browser the multipart boundary; the
 * schema types the file as a string (binary), hence the cast.
 */
export const attachCertificateFileMutation = (instrumentId: number) =>
  mutationOptions({
    mutationFn: async ({ certificateId, file }: { certificateId: number; file: File }) => {
      const form = new FormData();
      form.append("file", file, file.name);
      return unwrap(
        await api.PUT(FILE_PATH, {
          params: { path: { instrument_id: instrumentId, certificate_id: certificateId } },
          body: form as unknown as FileBody,
        }),
      );
    },
  });

/** The stored document as a Blob, fetched with the bearer token (a plain link could not send it). */
export async function fetchCertificateFile(instrumentId: number, certificateId: number): Promise<Blob> {
  return unwrap(
    await api.GET(FILE_PATH, {
      params: { path: { instrument_id: instrumentId, certificate_id: certificateId } },
      parseAs: "blob",
    }),
  );
}
