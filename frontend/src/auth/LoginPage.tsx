import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, Navigate, useLocation, useNavigate } from "react-router-dom";

import { ErrorMessage } from "../layout/ErrorMessage";
import { loginMutation } from "./queries";
import type { LoginState } from "./RequireAuth";
import { setToken, useToken } from "./session";

export function LoginPage() {
  const navigate = useNavigate();
  const location = useLocation();
  const queryClient = useQueryClient();
  const token = useToken();
  const state = (location.state ?? {}) as LoginState;
  const next = state.from && state.from !== "/login" ? state.from : "/coil-systems";
  const [email, setEmail] = useState("");
  const [password, setPassword] = useState("");
  const login = useMutation({
    ...loginMutation(),
    onSuccess: (data) => {
      queryClient.clear();
      setToken(data.access_token);
      navigate(next, { replace: true });
    },
  });

  if (token && !login.isPending) return <Navigate to={next} replace />;

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    login.mutate({ email: email.trim(), password });
  }

  return (
    <main className="login">
      <h1>Gausslab</h1>
      <p className="muted">Magnetic calibration laboratory</p>
      <form onSubmit={submit} className="card form" aria-labelledby="login-heading">
        <h2 id="login-heading">Log in</h2>
        {state.expired && !login.error && (
          <p role="status" className="notice">
            Your session has ended. Please log in again.
          </p>
        )}
        <label htmlFor="login-email">Email</label>
        <input
          id="login-email"
          type="email"
          autoComplete="username"
          required
          value={email}
          onChange={(e) => setEmail(e.target.value)}
        />
        <label htmlFor="login-password">Password</label>
        <input
          id="login-password"
          type="password"
          autoComplete="current-password"
          required
          value={password}
          onChange={(e) => setPassword(e.target.value)}
        />
        <ErrorMessage error={login.error} title="Could not log in" />
        <button type="submit" disabled={login.isPending}>
          {login.isPending ? "Logging in…" : "Log in"}
        </button>
      </form>
      <p>
        <Link to="/verify">Verify a certificate</Link> <span className="muted">— no login needed.</span>
      </p>
    </main>
  );
}
