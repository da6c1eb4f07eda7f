import { mutationOptions, queryOptions } from "@tanstack/react-query";

import { api } from "../api/client";
import { unwrap } from "../api/errors";

export const meQuery = () =>
  queryOptions({
    queryKey: ["auth", "me"],
    queryFn: async ({ signal }) => unwrap(await api.GET("/api/v1/auth/me", { signal })),
    staleTime: 5 * 60_000,
  });

export interface Credentials {
  email: string;
  password: string;
}

/** OAuth2 password form: username=email, password, as application/x-www-form-urlencoded. */
export const loginMutation = () =>
  mutationOptions({
    mutationFn: async ({ email, password }: Credentials) =>
      unwrap(
        await api.POST("/api/v1/auth/token", {
          body: { username: email, password, scope: "" },
          bodySerializer: (body) =>
            new URLSearchParams({ username: body.username, password: body.password }),
          headers: { "Content-Type": "application/x-www-form-urlencoded" },
        }),
      ),
  });
