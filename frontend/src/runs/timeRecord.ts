/**
 * A run's time record as the browser accumulates it: samples arrive in pages (by id) and
 * are split into one series per channel, with times as milliseconds since the epoch (UTC),
 * which plotly's date axes take directly.
 */
import { parseUtc } from "../format/quantity";

export interface SampleLike {
  id: number;
  time: string;
  channel: string;
  value: number;
  step: number | null;
}

export interface Series {
  /** milliseconds since 1970-01-01 UTC */
  time_ms: number[];
  value: number[];
  step: (number | null)[];
}

export interface TimeRecord {
  /** pass as after_id to fetch the samples that follow */
  nextAfterId: number;
  /** number of samples held, all channels */
  count: number;
  channels: Readonly<Record<string, Series>>;
}

export const FIELD_CHANNEL = "field_nt";
/** The coil current of a single-axis run; runs on several axes record `current_<axis>_a`. */
export const CURRENT_CHANNEL = "current_a";
/** The axes whose current channels are always asked for (the lab's coil systems have these). */
const USUAL_AXES = ["X", "Y", "Z"] as const;

/** The current channel of `axis` in a run that drives several axes: `current_X_a`. */
export const axisCurrentChannel = (axis: string): string => `current_${axis}_a`;

/**
 * The channels the time record plots: the total field, the single-axis current and one
 * current per axis (X, Y, Z and any other axis the run names), without duplicates.
 */
export function plottedChannels(axes: readonly string[] = []): string[] {
  return [FIELD_CHANNEL, CURRENT_CHANNEL, ...new Set([...USUAL_AXES, ...axes].map(axisCurrentChannel))];
}

/** The axis a current channel belongs to: "" for `current_a`, "X" for `current_X_a`; null if not a current. */
export function currentAxisOf(channel: string): string | null {
  if (channel === CURRENT_CHANNEL) return "";
  const match = /^current_(.+)_a$/.exec(channel);
  return match ? match[1]! : null;
}

/**
 * The current channels a record holds, `current_a` first, then per axis in name order.
 * A record with none yet gives `current_a`, so that the plot keeps its current panel.
 */
export function currentChannelsOf(record: TimeRecord): string[] {
  const present = Object.keys(record.channels)
    .filter((name) => currentAxisOf(name) !== null)
    .sort((a, b) => (currentAxisOf(a) ?? "").localeCompare(currentAxisOf(b) ?? ""));
  return present.length > 0 ? present : [CURRENT_CHANNEL];
}

export const emptyTimeRecord: TimeRecord = { nextAfterId: 0, count: 0, channels: {} };

/**
 * A new record with `samples` appended to their channels. The record passed in is not
 * changed; untouched channels keep their arrays, so the cost is one copy per page.
 */
export function appendSamples(
  record: TimeRecord,
  samples: readonly SampleLike[],
  nextAfterId: number,
): TimeRecord {
  if (samples.length === 0) {
    return nextAfterId === record.nextAfterId ? record : { ...record, nextAfterId };
  }
  const added: Record<string, Series> = {};
  for (const sample of samples) {
    const series = (added[sample.channel] ??= { time_ms: [], value: [], step: [] });
    series.time_ms.push(parseUtc(sample.time));
    series.value.push(sample.value);
    series.step.push(sample.step);
  }
  const channels: Record<string, Series> = { ...record.channels };
  for (const [name, extra] of Object.entries(added)) {
    const old = channels[name];
    channels[name] = old
      ? {
          time_ms: old.time_ms.concat(extra.time_ms),
          value: old.value.concat(extra.value),
          step: old.step.concat(extra.step),
        }
      : extra;
  }
  return { nextAfterId, count: record.count + samples.length, channels };
}

/** The last value of a channel, if any. */
export function latest(record: TimeRecord, channel: string): { time_ms: number; value: number } | null {
  const series = record.channels[channel];
  const i = series ? series.value.length - 1 : -1;
  if (!series || i < 0) return null;
  return { time_ms: series.time_ms[i]!, value: series.value[i]! };
}
