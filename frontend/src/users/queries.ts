import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api, type Schemas } from "../api/client";
import { unwrap } from "../api/errors";
import type { Role } from "./accounts";

export interface UserFilters {
  q: string;
  role: Role | "";
  /** "true": active only, "false": deactivated only, "": both. */
  active: "" | "true" | "false";
}

export const userKeys = {
  all: ["users"] as const,
  list: (filters: UserFilters, limit: number, offset: number) => ["users", "list", { ...filters, limit, offset }] as const,
};

export const tokenKeys = {
  all: ["auth", "tokens"] as const,
  list: (limit: number, offset: number) => ["auth", "tokens", { limit, offset }] as const,
};

/** The accounts by email (admin and auditor). */
export const userListQuery = (filters: UserFilters, limit = 50, offset = 0) =>
  queryOptions({
    queryKey: userKeys.list(filters, limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(
        await api.GET("/api/v1/users", {
          params: {
            query: {
              ...(filters.q ? { q: filters.q } : {}),
              ...(filters.role ? { role: filters.role } : {}),
              ...(filters.active ? { active: filters.active === "true" } : {}),
              limit,
              offset,
            },
          },
          signal,
        }),
      ),
  });

export const createUserMutation = () =>
  mutationOptions({
    mutationFn: async (body: Schemas["UserCreate"]) => unwrap(await api.POST("/api/v1/users", { body })),
  });

/** `body.version` is the one read (stale → 409). */
export const updateUserMutation = (id: number) =>
  mutationOptions({
    mutationFn: async (body: Schemas["UserUpdate"]) =>
      unwrap(await api.PATCH("/api/v1/users/{user_id}", { params: { path: { user_id: id } }, body })),
  });

/** The caller's own API tokens, newest first, revoked ones included (never a secret). */
export const tokenListQuery = (limit = 50, offset = 0) =>
  queryOptions({
    queryKey: tokenKeys.list(limit, offset),
    queryFn: async ({ signal }) =>
      unwrap(await api.GET("/api/v1/auth/tokens", { params: { query: { limit, offset } }, signal })),
  });

/** The answer holds the secret, once: keep it out of the query cache. */
export const createTokenMutation = () =>
  mutationOptions({
    mutationFn: async (body: Schemas["ApiTokenCreate"]) => unwrap(await api.POST("/api/v1/auth/tokens", { body })),
  });

export const revokeTokenMutation = () =>
  mutationOptions({
    mutationFn: async (id: number) =>
      unwrap(await api.POST("/api/v1/auth/tokens/{token_id}/revoke", { params: { path: { token_id: id } } })),
  });
