/**
 * Live view of a run while it is acquired: merges the stream's state into the run's query
 * cache, appends new samples to its time record, and collects the acquisition events.
 */
import { useQueryClient } from "@tanstack/react-query";
import { useEffect, useState } from "react";

import type { Schemas } from "../api/client";
import { runKeys } from "./queries";
import { streamRun, type RunEvent, type RunLive } from "./liveStream";
import { appendSamples, emptyTimeRecord, type TimeRecord } from "./timeRecord";

const PLOTTED = new Set(["field_nt", "current_a"]);

export interface RunLiveView {
  live: RunLive | null;
  events: RunEvent[];
}

/**
 * Stream run `id` while `active`, once `ready` (its time record loaded: the stream starts
 * after the last sample held, so the record neither misses nor repeats one).
 */
export function useRunLive(id: number, active: boolean, ready: boolean): RunLiveView {
  const queryClient = useQueryClient();
  const [live, setLive] = useState<RunLive | null>(null);
  const [events, setEvents] = useState<RunEvent[]>([]);

  useEffect(() => {
    if (!active || !ready) return;
    const controller = new AbortController();
    const startAfter = queryClient.getQueryData<TimeRecord>(runKeys.samples(id))?.nextAfterId ?? 0;
    setEvents([]); // the stream sends every event from the start
    void streamRun(
      id,
      `${startAfter}:0`,
      (message) => {
        if (message.kind === "run") {
          setLive(message.data);
          const { step: _step, eta_s: _eta, remaining_station_s: _rest, repetitions: _reps, ...run } =
            message.data;
          queryClient.setQueryData<Schemas["RunRead"]>(runKeys.detail(id), (old) =>
            old ? { ...old, ...run } : old,
          );
        } else if (message.kind === "samples") {
          const page = message.data;
          queryClient.setQueryData<TimeRecord>(runKeys.samples(id), (old) =>
            appendSamples(
              old ?? emptyTimeRecord,
              page.items.filter((s) => PLOTTED.has(s.channel)),
              page.next_after_id,
            ),
          );
        } else {
          setEvents((old) => [...old, message.data]);
        }
      },
      controller.signal,
    ).then(() => {
      // settled: fetch the run once more for what the stream does not carry (result, certificate)
      if (!controller.signal.aborted) void queryClient.invalidateQueries({ queryKey: runKeys.detail(id) });
    });
    return () => controller.abort();
  }, [id, active, ready, queryClient]);

  return { live, events };
}
