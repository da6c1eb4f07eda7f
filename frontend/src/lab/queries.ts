import { queryOptions } from "@tanstack/react-query";

import { api } from "../api/client";
import { unwrap } from "../api/errors";

export const coilSystemKeys = {
  all: ["coil-systems"] as const,
  list: (limit: number, offset: number) => ["coil-systems", "list", { limit, offset }] as const,
  detail: (id: number) => ["coil-systems", "detail", id] as const,
};

export const coilSystemListQuery = (limit = 50, offset = 0) =>
  queryOptions({
    queryKey: coilSystemKeys.list(limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/coil-systems", { params: { query: { limit, offset } }, signal })),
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
