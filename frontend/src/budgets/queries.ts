import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type BudgetRow = Schemas["BudgetRow"];
export type BudgetTemplate = Schemas["BudgetTemplateRead"];
export type BudgetTemplateCreate = Schemas["BudgetTemplateCreate"];
export type RunBudget = Schemas["RunBudgetRead"];
export type RunBudgetCreate = Schemas["RunBudgetCreate"];

export const budgetKeys = {
  templates: ["budget-templates"] as const,
  templateList: (procedure: BudgetProcedure | "", allVersions: boolean) =>
    ["budget-templates", "list", { procedure, allVersions }] as const,
  run: (runId: number) => ["runs", "detail", runId, "budget"] as const,
  runVersions: (runId: number) => ["runs", "detail", runId, "budget", "versions"] as const,
};

/**
 * The templates: the newest version of each procedure, or every version of one procedure
 * (`allVersions`), newest first as the server gives them.
 */
export type BudgetProcedure = BudgetTemplate["procedure"];

export const budgetTemplatesQuery = (procedure: BudgetProcedure | "" = "", allVersions = false) =>
  queryOptions({
    queryKey: budgetKeys.templateList(procedure, allVersions),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/budget-templates", {
          params: {
            query: { ...(procedure ? { procedure } : {}), all_versions: allVersions, limit: 500, offset: 0 },
          },
          signal,
        }),
      ),
  });

/** A new version of a procedure's template; `based_on_version` is the one read (stale → 409). */
export const createBudgetTemplateMutation = () =>
  mutationOptions({
    mutationFn: async (body: BudgetTemplateCreate) => unwrap(await api.POST("/api/v1/budget-templates", { body })),
  });

/** The run's newest budget (version 1 is made on the first read). */
export const runBudgetQuery = (runId: number) =>
  queryOptions({
    queryKey: budgetKeys.run(runId),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/runs/{run_id}/budget", { params: { path: { run_id: runId } }, signal })),
  });

export const runBudgetVersionsQuery = (runId: number) =>
  queryOptions({
    queryKey: budgetKeys.runVersions(runId),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/runs/{run_id}/budget/versions", {
          params: { path: { run_id: runId }, query: { limit: 500, offset: 0 } },
          signal,
        }),
      ),
  });

/** A new version of the run's budget; `version` is the one read (stale or solved → 409). */
export const saveRunBudgetMutation = (runId: number) =>
  mutationOptions({
    mutationFn: async (body: RunBudgetCreate) =>
      unwrap(await api.POST("/api/v1/runs/{run_id}/budget", { params: { path: { run_id: runId } }, body })),
  });
