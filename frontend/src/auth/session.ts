/**
 * The bearer token of this browser tab, kept in sessionStorage. Components subscribe with
 * useToken(); clearing the token (log out, or any 401) sends the user back to the login page.
 */
import { useSyncExternalStore } from "react";

const TOKEN_KEY = "gausslab.token";
const listeners = new Set<() => void>();
let expired = false;

function notify(): void {
  for (const listener of listeners) listener();
}

export function getToken(): string | null {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(token: string): void {
  sessionStorage.setItem(TOKEN_KEY, token);
  expired = false;
  notify();
}

/** Forget the token; `because401` marks that the server refused it (the session ended). */
export function clearToken({ because401 = false } = {}): void {
  if (getToken() === null) return;
  sessionStorage.removeItem(TOKEN_KEY);
  expired = because401;
  notify();
}

/** Whether the last token was dropped because the server no longer accepted it. */
export function sessionExpired(): boolean {
  return expired;
}

function subscribe(listener: () => void): () => void {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

export function useToken(): string | null {
  return useSyncExternalStore(subscribe, getToken);
}
