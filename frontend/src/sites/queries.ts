import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";

export type Site = Schemas["SiteRead"];
export type SiteDetail = Schemas["SiteDetail"];
export type SiteSurvey = Schemas["SiteSurveyRead"];
export type SiteCreate = Schemas["SiteCreate"];
export type SiteUpdate = Schemas["SiteUpdate"];
export type SiteSurveyCreate = Schemas["SiteSurveyCreate"];

export const siteKeys = {
  all: ["sites"] as const,
  list: (q: string, limit: number, offset: number) => ["sites", "list", { q, limit, offset }] as const,
  detail: (id: number) => ["sites", "detail", id] as const,
};

/** The sites whose name or location contains `q` (blank: all). */
export const siteListQuery = (q = "", limit = 50, offset = 0) =>
  queryOptions({
    queryKey: siteKeys.list(q, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/sites", {
          params: { query: { ...(q ? { q } : {}), limit, offset } },
          signal,
        }),
      ),
  });

/** The site with its surveys, newest first. */
export const siteQuery = (id: number) =>
  queryOptions({
    queryKey: siteKeys.detail(id),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/sites/{site_id}", { params: { path: { site_id: id } }, signal })),
  });

export const createSiteMutation = () =>
  mutationOptions({
    mutationFn: async (body: SiteCreate) => unwrap(await api.POST("/api/v1/sites", { body })),
  });

/** `body.version` is the one read (stale → 409). */
export const updateSiteMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: SiteUpdate) =>
      unwrap(await api.PATCH("/api/v1/sites/{site_id}", { params: { path: { site_id: id } }, body })),
  });

export const addSurveyMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: SiteSurveyCreate) =>
      unwrap(await api.POST("/api/v1/sites/{site_id}/surveys", { params: { path: { site_id: id } }, body })),
  });
