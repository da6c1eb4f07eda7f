/**
 * Live view of a run while it is acquired: merges the stream's state into the run's query
 * cache, appends new samples to its time record, and collects the acquisition events.
 */
import { useQueryClient } from "@tanstack/react-query";
import { useEffect, useState } from "react";

import type { Schemas } from "../api/client";
import { runKeys } from "./queries";
import { streamRun, type RunEvent, type RunLive } from "./liveStream";
import { appendSamples, emptyTimeRecord, plottedChannels, type TimeRecord } from "./timeRecord";

export interface RunLiveView {
  live: RunLive | null;
  events: RunEvent[];
}

/**
 * Stream run `id` while `active`, once `ready` (its time record loaded: the stream starts
 * after the last sample held, so the record neither misses nor repeats one). `axes`: the run's
 * axes; the record keeps the channels runSamplesQuery fetches (field, per-axis currents).
 */
export function useRunLive(
  id: number,
  active: boolean,
  ready: boolean,
  axes: readonly string[] = [],
): RunLiveView {
  const queryClient = useQueryClient();
  const [live, setLive] = useState<RunLive | null>(null);
  const [events, setEvents] = useState<RunEvent[]>([]);
  const axesKey = axes.join("\n"); // a new array each render must not restart the stream

  useEffect(() => {
    if (!active || !ready) return;
    const plotted = new Set(plottedChannels(axesKey ? axesKey.split("\n") : []));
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
          const before = queryClient.getQueryData<Schemas["RunRead"]>(runKeys.detail(id))?.state;
          queryClient.setQueryData<Schemas["RunRead"]>(runKeys.detail(id), (old) =>
            old ? { ...old, ...run } : old,
          );
          // A new state: fetch the run for what the stream does not carry (station times,
          // result, certificate). Settled, the page stops this stream as soon as it sees the
          // state, so the end of the stream below may never be seen.
          if (before !== undefined && before !== run.state) {
            void queryClient.invalidateQueries({ queryKey: runKeys.detail(id), exact: true });
          }
        } else if (message.kind === "samples") {
          const page = message.data;
          queryClient.setQueryData<TimeRecord>(runKeys.samples(id), (old) =>
            appendSamples(
              old ?? emptyTimeRecord,
              page.items.filter((s) => plotted.has(s.channel)),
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
  }, [id, active, ready, axesKey, queryClient]);

  return { live, events };
}
