import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type RunReview = Schemas["RunReviewRead"];
export type Approval = Schemas["ApprovalRead"];

export const reviewKeys = {
  run: (runId: number) => ["runs", "detail", runId, "reviews"] as const,
};

/** The run's review history, oldest first. */
export const reviewsQuery = (runId: number) =>
  queryOptions({
    queryKey: reviewKeys.run(runId),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/runs/{run_id}/reviews", {
          params: { path: { run_id: runId }, query: { limit: 500 } },
          signal,
        }),
      ),
  });

const path = (runId: number) => ({ params: { path: { run_id: runId } } });

/** solved → submitted (admin, technician). */
export const submitRunMutation = (runId: number) =>
  mutationOptions({
    mutationFn: async (comment: string) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/submit", { ...path(runId), body: { comment } })),
  });

/** submitted → approved, by a second person (four eyes: a 422 otherwise). */
export const approveRunMutation = (runId: number) =>
  mutationOptions({
    mutationFn: async (comment: string) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/approve", { ...path(runId), body: { comment } })),
  });

/** submitted → solved, with the comment that says what to look at (required). */
export const returnRunMutation = (runId: number) =>
  mutationOptions({
    mutationFn: async (comment: string) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/return", { ...path(runId), body: { comment } })),
  });
