import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type Comparison = Schemas["ComparisonRead"];
export type ComparisonDetail = Schemas["ComparisonDetail"];
export type ComparisonCreate = Schemas["ComparisonCreate"];
export type MeasurandComparison = Schemas["MeasurandComparison"];
export type Entry = Schemas["EntryRead"];
export type EntryCreate = Schemas["EntryCreate"];
export type EntryOutcome = Schemas["EntryOutcome"];

export const comparisonKeys = {
  all: ["comparisons"] as const,
  list: (q: string, limit: number, offset: number) => ["comparisons", "list", { q, limit, offset }] as const,
  detail: (id: number) => ["comparisons", "detail", id] as const,
};

/** The comparisons whose title contains `q` (blank: all). */
export const comparisonListQuery = (q = "", limit = 50, offset = 0) =>
  queryOptions({
    queryKey: comparisonKeys.list(q, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/comparisons", {
          params: { query: { ...(q ? { q } : {}), limit, offset } },
          signal,
        }),
      ),
  });

/** The entries, and per measurand each entry's difference and E_n against the reference (k = 2). */
export const comparisonQuery = (id: number) =>
  queryOptions({
    queryKey: comparisonKeys.detail(id),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/comparisons/{comparison_id}", {
          params: { path: { comparison_id: id } },
          signal,
        }),
      ),
  });

export const createComparisonMutation = () =>
  mutationOptions({
    mutationFn: async (body: ComparisonCreate) => unwrap(await api.POST("/api/v1/comparisons", { body })),
  });

export const addEntryMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: EntryCreate) =>
      unwrap(
        await api.POST("/api/v1/comparisons/{comparison_id}/entries", {
          params: { path: { comparison_id: id } },
          body,
        }),
      ),
  });

/** Another laboratory's results from a CSV file: all rows or none (a 422 names the line). */
export const importEntriesMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (file: File) => {
      const form = new FormData();
      form.append("file", file);
      return unwrap(
        await api.POST("/api/v1/comparisons/{comparison_id}/import", {
          params: { path: { comparison_id: id } },
          body: form as unknown as Schemas["Body_import_entries_api_v1_comparisons__comparison_id__import_post"],
        }),
      );
    },
  });

/** The report (PDF) as a Blob, fetched with the bearer token. */
export async function fetchComparisonReport(id: number): Promise<Blob> {
  return unwrap(
    await api.GET("/api/v1/comparisons/{comparison_id}/report.pdf", {
      params: { path: { comparison_id: id } },
      parseAs: "blob",
    }),
  ) as Blob;
}
