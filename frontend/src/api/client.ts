/** The typed API client, generated from the backend's OpenAPI schema (src/api/schema.d.ts). */
import createClient, { type Middleware } from "openapi-fetch";

import { clearToken, getToken } from "../auth/session";
import type { components, paths } from "./schema";

export type Schemas = components["schemas"];

const TOKEN_PATH = "/api/v1/auth/token";

const bearer: Middleware = {
  onRequest({ request }) {
    const token = getToken();
    if (token) request.headers.set("Authorization", `Bearer ${token}`);
    return request;
  },
  onResponse({ request, response }) {
    if (response.status === 401 && !new URL(request.url).pathname.endsWith(TOKEN_PATH)) {
      clearToken({ because401: true });
    }
    return response;
  },
};

export const api = createClient<paths>({ baseUrl: window.location.origin });
api.use(bearer);
