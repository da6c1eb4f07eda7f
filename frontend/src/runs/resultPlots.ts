/**
 * The shapes behind the run page's result plots: where each repetition goes on the time axis
 * (thesis Figs 20, 21, 24–26 plot the repetitions against time) and the residuals of the
 * repetitions about their mean. Pure.
 */
import type { Repetitions } from "./RepetitionPlot";

export interface RepetitionAxis {
  /** one x per repetition of the series (index or time) */
  x: number[];
  title: string;
  /** whether x is time (else the repetition number) */
  time: boolean;
  /** "s" or "min" for time; "" for the repetition number */
  unit: string;
}

/** Above this span (s) time is shown in minutes. */
export const MINUTES_FROM_S = 600;

/**
 * The x of each of `count` repetitions: `repetition_time_s` of the details (seconds since the
 * first step, station clock) when it has a finite time for every repetition, else the
 * repetition's number.
 */
export function repetitionAxis(details: { [key: string]: unknown }, count: number): RepetitionAxis {
  const times = details["repetition_time_s"];
  const usable =
    Array.isArray(times) &&
    times.length === count &&
    count > 0 &&
    times.every((t) => typeof t === "number" && Number.isFinite(t));
  if (!usable) {
    return { x: Array.from({ length: count }, (_, i) => i), title: "Repetition", time: false, unit: "" };
  }
  const seconds = times as number[];
  const span = Math.max(...seconds) - Math.min(...seconds);
  if (span > MINUTES_FROM_S) {
    return {
      x: seconds.map((t) => t / 60),
      title: "Time since the first step (min, station clock)",
      time: true,
      unit: "min",
    };
  }
  return { x: seconds, title: "Time since the first step (s, station clock)", time: true, unit: "s" };
}

export const mean = (values: readonly number[]): number =>
  values.length === 0 ? Number.NaN : values.reduce((sum, v) => sum + v, 0) / values.length;

export interface Residuals {
  /** repetition numbers of the repetitions used */
  index: number[];
  /** value − mean of the repetitions used */
  residual: number[];
  mean: number;
}

/** Each used repetition's value minus the mean of the used repetitions. */
export function residualsOf(reps: Pick<Repetitions, "index" | "value">): Residuals {
  const m = mean(reps.value);
  return { index: [...reps.index], residual: reps.value.map((v) => v - m), mean: m };
}
