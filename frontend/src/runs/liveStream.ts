/**
 * The run's live stream (GET /api/v1/runs/{id}/live, Server-Sent Events) read with fetch,
 * because EventSource cannot send the bearer header. Messages: `run` (RunLive), `samples`
 * (SamplePage), `event` (RunEventRead). On a dropped connection it reconnects with the last
 * id it saw (`Last-Event-ID`), so nothing is missed or received twice; it stops when the
 * server ends the stream (the run has settled) or the signal aborts.
 */
import { createParser, type EventSourceMessage } from "eventsource-parser";

import type { Schemas } from "../api/client";
import { getToken } from "../auth/session";

export type RunLive = Schemas["RunLive"];
export type SamplePage = Schemas["SamplePage"];
export type RunEvent = Schemas["RunEventRead"];

export type LiveMessage =
  | { kind: "run"; data: RunLive }
  | { kind: "samples"; data: SamplePage }
  | { kind: "event"; data: RunEvent };

const RECONNECT_MS = 1000;

/** One SSE message as a typed LiveMessage; null for kinds this client does not know. */
export function parseLiveMessage(message: EventSourceMessage): LiveMessage | null {
  switch (message.event) {
    case "run":
      return { kind: "run", data: JSON.parse(message.data) as RunLive };
    case "samples":
      return { kind: "samples", data: JSON.parse(message.data) as SamplePage };
    case "event":
      return { kind: "event", data: JSON.parse(message.data) as RunEvent };
    default:
      return null;
  }
}

/** Stream run `runId` from `after` ("<sample id>:<event id>") until it settles. */
export async function streamRun(
  runId: number,
  after: string,
  onMessage: (message: LiveMessage) => void,
  signal: AbortSignal,
): Promise<void> {
  let lastId = after;
  while (!signal.aborted) {
    let ended = false;
    try {
      const response = await fetch(`/api/v1/runs/${runId}/live?after=${encodeURIComponent(lastId)}`, {
        headers: { Authorization: `Bearer ${getToken() ?? ""}`, Accept: "text/event-stream" },
        signal,
      });
      if (!response.ok || !response.body) throw new Error(`live stream: HTTP ${response.status}`);
      const parser = createParser({
        onEvent(message) {
          if (message.id) lastId = message.id;
          const parsed = parseLiveMessage(message);
          if (parsed) onMessage(parsed);
        },
      });
      const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
      for (;;) {
        const { done, value } = await reader.read();
        if (done) break;
        parser.feed(value);
      }
      ended = true; // the server closed the stream: the run has settled
    } catch (error) {
      if (signal.aborted) return;
      console.warn("live stream interrupted, reconnecting", error);
    }
    if (ended) return;
    await new Promise((resolve) => setTimeout(resolve, RECONNECT_MS));
  }
}
