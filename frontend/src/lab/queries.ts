import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";
import type { Plane } from "./homogeneity";

export type CoilSystem = Schemas["CoilSystemRead"];
export type CoilSystemCreate = Schemas["CoilSystemCreate"];
export type CoilSystemUpdate = Schemas["CoilSystemUpdate"];
export type ParameterSet = Schemas["ParameterSetRead"];
export type HomogeneityMap = Schemas["HomogeneityMap"];

export const coilSystemKeys = {
  all: ["coil-systems"] as const,
  list: (q: string, limit: number, offset: number) => ["coil-systems", "list", { q, limit, offset }] as const,
  detail: (id: number) => ["coil-systems", "detail", id] as const,
  parameterSets: (id: number) => ["coil-systems", "detail", id, "parameter-sets"] as const,
  homogeneity: (id: number, plane: Plane) => ["coil-systems", "detail", id, "homogeneity", plane] as const,
};

/** The coil systems whose name or description contains `q` (blank: all). */
export const coilSystemListQuery = (limit = 50, offset = 0, q = "") =>
  queryOptions({
    queryKey: coilSystemKeys.list(q, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/coil-systems", {
          params: { query: { ...(q ? { q } : {}), limit, offset } },
          signal,
        }),
      ),
  });

export const coilSystemQuery = (id: number) =>
  queryOptions({
    queryKey: coilSystemKeys.detail(id),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/coil-systems/{coil_system_id}", {
          params: { path: { coil_system_id: id } },
          signal,
        }),
      ),
  });

/** Every version of the calibrated parameters, oldest first. */
export const parameterSetsQuery = (id: number) =>
  queryOptions({
    queryKey: coilSystemKeys.parameterSets(id),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/coil-systems/{coil_system_id}/parameter-sets", {
          params: { path: { coil_system_id: id }, query: { limit: 500, offset: 0 } },
          signal,
        }),
      ),
  });

/** The relative deviation of the field in a plane through the centre (422 without a geometry). */
export const homogeneityMapQuery = (id: number, plane: Plane) =>
  queryOptions({
    queryKey: coilSystemKeys.homogeneity(id, plane),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/coil-systems/{coil_system_id}/homogeneity-map", {
          params: { path: { coil_system_id: id }, query: { plane } },
          signal,
        }),
      ),
    // computed from the geometry: it changes only when the system is edited
    staleTime: 5 * 60_000,
  });

export const createCoilSystemMutation = () =>
  mutationOptions({
    mutationFn: async (body: CoilSystemCreate) => unwrap(await api.POST("/api/v1/coil-systems", { body })),
  });

/** `body.version` is the one read (stale → 409). */
export const updateCoilSystemMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: CoilSystemUpdate) =>
      unwrap(
        await api.PATCH("/api/v1/coil-systems/{coil_system_id}", {
          params: { path: { coil_system_id: id } },
          body,
        }),
      ),
  });

/** Reviewers: a new parameter version from solved runs of the system. */
export const parameterSetsFromRunsMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: Schemas["ParameterSetFromRuns"]) =>
      unwrap(
        await api.POST("/api/v1/coil-systems/{coil_system_id}/parameter-sets/from-runs", {
          params: { path: { coil_system_id: id } },
          body,
        }),
      ),
  });
