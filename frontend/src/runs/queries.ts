import { mutationOptions, queryOptions, type QueryClient } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";
import { isSettled } from "./states";
import { appendSamples, emptyTimeRecord, plottedChannels, type TimeRecord } from "./timeRecord";

export const POLL_MS = 1000;
export const SAMPLE_PAGE = 5000;

export const runKeys = {
  all: ["runs"] as const,
  list: (limit: number, offset: number) => ["runs", "list", { limit, offset }] as const,
  detail: (id: number) => ["runs", "detail", id] as const,
  samples: (id: number) => ["runs", "detail", id, "samples"] as const,
  events: (id: number) => ["runs", "detail", id, "events"] as const,
};

export const runListQuery = (limit = 50, offset = 0) =>
  queryOptions({
    queryKey: runKeys.list(limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/runs", { params: { query: { limit, offset } }, signal })),
    // keep the list current while any run on the page is still going
    refetchInterval: (query) =>
      query.state.data?.items.some((run) => !isSettled(run.state)) ? 2 * POLL_MS : false,
  });

/**
 * A run. While it is going the live stream keeps it current (useRunLive); the slow poll is
 * the fallback should the stream be down.
 */
export const runQuery = (id: number) =>
  queryOptions({
    queryKey: runKeys.detail(id),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/runs/{run_id}", { params: { path: { run_id: id } }, signal })),
    refetchInterval: (query) => (isSettled(query.state.data?.state) ? false : 5 * POLL_MS),
  });

/** What happened during acquisition (interlocks, pauses, resumes), for a settled run. */
export const runEventsQuery = (id: number) =>
  queryOptions({
    queryKey: runKeys.events(id),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/runs/{run_id}/events", { params: { path: { run_id: id } }, signal })),
  });

/**
 * A run's time record, fetched incrementally: each fetch asks only for the samples after
 * the ones already held (after_id) and appends them, draining the backlog page by page.
 * While the run is going, the live stream appends what follows. `axes`: the run's axes, whose
 * per-axis currents (`current_X_a`) are plotted besides the field and `current_a`.
 */
export const runSamplesQuery = (queryClient: QueryClient, id: number, axes: readonly string[] = []) =>
  queryOptions({
    queryKey: runKeys.samples(id),
    queryFn: async ({ signal }): Promise<TimeRecord> => {
      const channel = plottedChannels(axes);
      let record = queryClient.getQueryData<TimeRecord>(runKeys.samples(id)) ?? emptyTimeRecord;
      for (;;) {
        const page = unwrap(
          await api.GET("/api/v1/runs/{run_id}/samples", {
            params: {
              path: { run_id: id },
              // the plotted channels only (quality readings are a third of the record)
              query: { after_id: record.nextAfterId, limit: SAMPLE_PAGE, channel },
            },
            signal,
          }),
        );
        record = appendSamples(record, page.items, page.next_after_id);
        if (page.items.length < SAMPLE_PAGE) return record;
      }
    },
    // the record only grows; comparing 10^4 points deeply on every update is wasted work
    structuralSharing: false,
    staleTime: Infinity,
  });

export type CoilConstantRunCreate = Schemas["CoilConstantRunCreate"];
/** The body of POST /api/v1/runs: one schema per procedure, chosen by `procedure`. */
export type RunCreate =
  | Schemas["CoilConstantRunCreate"]
  | Schemas["OrthogonalityRunCreate"]
  | Schemas["MagnetometerRunCreate"]
  | Schemas["AmbientSurveyRunCreate"];

export const startRunMutation = () =>
  mutationOptions({
    mutationFn: async (body: RunCreate) => unwrap(await api.POST("/api/v1/runs", { body })),
  });

type ImportBody = Schemas["Body_import_run_api_v1_runs_import_post"];

/**
 * Import time records (POST /api/v1/runs/import, multipart): the files and the form fields in
 * one FormData (see importForm.ts). The client's middleware adds the bearer header; the browser
 * sets the multipart boundary. The schema types the files as strings (binary), hence the cast.
 */
export const importRunMutation = () =>
  mutationOptions({
    mutationFn: async (form: FormData) =>
      unwrap(await api.POST("/api/v1/runs/import", { body: form as unknown as ImportBody })),
  });

/** Ask a queued or running run to stop; the station de-energises the coils and keeps the data. */
export const abortRunMutation = () =>
  mutationOptions({
    mutationFn: async (runId: number) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/abort", { params: { path: { run_id: runId } } })),
  });

/** Pause a running run: coils de-energised; on resume its current repetition is recorded again. */
export const pauseRunMutation = () =>
  mutationOptions({
    mutationFn: async (runId: number) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/pause", { params: { path: { run_id: runId } } })),
  });

/** Resume a paused run from its last complete repetition. */
export const resumeRunMutation = () =>
  mutationOptions({
    mutationFn: async (runId: number) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/resume", { params: { path: { run_id: runId } } })),
  });
