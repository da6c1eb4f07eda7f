import type { ReactNode } from "react";
import { Navigate, useLocation } from "react-router-dom";

import { sessionExpired, useToken } from "./session";

export interface LoginState {
  from?: string;
  expired?: boolean;
}

/** Children only with a token; otherwise (no token, or a 401 dropped it) the login page. */
export function RequireAuth({ children }: { children: ReactNode }) {
  const token = useToken();
  const location = useLocation();
  if (!token) {
    const state: LoginState = {
      from: location.pathname + location.search,
      expired: sessionExpired(),
    };
    return <Navigate to="/login" replace state={state} />;
  }
  return children;
}
