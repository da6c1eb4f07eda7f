import type { Schemas } from "../api/client";

export type RunState = Schemas["RunState"];

/** States in which nothing more happens without a person acting: polling stops. */
const SETTLED: ReadonlySet<RunState> = new Set(["draft", "solved", "submitted", "approved", "aborted", "failed"]);
const ISSUABLE: ReadonlySet<RunState> = new Set(["solved", "submitted", "approved"]);

export const isSettled = (state: RunState | undefined): boolean =>
  state !== undefined && SETTLED.has(state);

export const isBroken = (state: RunState): boolean => state === "failed" || state === "aborted";

export const canIssueCertificate = (state: RunState): boolean => ISSUABLE.has(state);

export const stateLabel: Record<RunState, string> = {
  draft: "draft",
  queued: "queued",
  running: "running",
  paused: "paused",
  acquired: "acquired",
  solving: "solving",
  solved: "solved",
  submitted: "awaiting review",
  approved: "approved",
  aborted: "aborted",
  failed: "failed",
};
