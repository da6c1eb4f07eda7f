/**
 * A value of each repetition over time (thesis Figs 20, 21, 24–26): the coil constant per
 * repetition with the result (their mean) and its U (k=2) band, or any other
 * `per_repetition_*` series of a result's details with its mean; and below each, the
 * residuals of the repetitions about their mean.
 */
import { Fragment, useId, useMemo } from "react";

import type { Schemas } from "../api/client";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { type RepetitionSeries, repetitionSeries } from "./resultDetails";
import { mean, repetitionAxis, residualsOf } from "./resultPlots";

type Result = Schemas["ResultRead"];

export interface Repetitions {
  index: number[];
  value: number[];
  excludedIndex: number[];
  excludedReason: string[];
}

/** The per-repetition values of a result's details (under `key`), split into used and excluded. */
export function repetitionsOf(details: Result["details"], key = "per_repetition_nt_per_a"): Repetitions {
  const raw = Array.isArray(details[key]) ? (details[key] as unknown[]) : [];
  const excluded = new Map<number, string>();
  if (Array.isArray(details["excluded"])) {
    for (const entry of details["excluded"] as unknown[]) {
      if (Array.isArray(entry) && typeof entry[0] === "number") {
        excluded.set(entry[0], String(entry[1] ?? ""));
      }
    }
  }
  const out: Repetitions = { index: [], value: [], excludedIndex: [], excludedReason: [] };
  raw.forEach((v, i) => {
    if (excluded.has(i)) {
      out.excludedIndex.push(i);
      out.excludedReason.push(excluded.get(i)!);
    } else if (typeof v === "number" && Number.isFinite(v)) {
      out.index.push(i);
      out.value.push(v);
    }
  });
  return out;
}

const capitalised = (text: string) => text.charAt(0).toUpperCase() + text.slice(1);

/** One plot per `per_repetition_*` series of the result's details (none: nothing). */
export function RepetitionPlots({ result }: { result: Result }) {
  const series = useMemo(() => repetitionSeries(result), [result]);
  return (
    <>
      {series.map((s) => (
        <Fragment key={s.key}>
          <RepetitionPlot result={result} series={s} />
          <ResidualPlot result={result} series={s} />
        </Fragment>
      ))}
    </>
  );
}

export function RepetitionPlot({ result, series }: { result: Result; series: RepetitionSeries }) {
  const headingId = useId();
  const reps = useMemo(() => repetitionsOf(result.details, series.key), [result.details, series.key]);
  const rawValues = series.values;
  const axis = useMemo(() => repetitionAxis(result.details, rawValues.length), [result.details, rawValues.length]);
  const unit = series.unit;
  const what = capitalised(series.quantity);

  const data = useMemo<PlotData[]>(() => {
    const x = spanOf(axis.x);
    const at = (i: number) => axis.x[i] ?? i;
    // the result's own series: the result and its U band; another: the mean of its values
    const centre = series.main ? result.value : reps.value.length ? mean(reps.value) : Number.NaN;
    const band: PlotData[] = series.main
      ? [
          {
            type: "scatter",
            mode: "lines",
            x: [...x, ...x.slice().reverse()],
            y: [
              result.value - result.expanded_uncertainty,
              result.value - result.expanded_uncertainty,
              result.value + result.expanded_uncertainty,
              result.value + result.expanded_uncertainty,
            ],
            fill: "toself",
            fillcolor: "rgba(31, 95, 168, 0.15)",
            line: { width: 0 },
            name: `U (k=${result.coverage_factor})`,
            hoverinfo: "skip",
          },
        ]
      : [];
    return [
      ...band,
      {
        type: "scatter",
        mode: "lines",
        x,
        y: [centre, centre],
        line: { color: "#1f5fa8", dash: "dash", width: 1 },
        name: series.main ? "result" : "mean",
        hoverinfo: "skip",
      },
      {
        type: "scatter",
        mode: "markers",
        x: reps.index.map(at),
        y: reps.value,
        customdata: reps.index,
        marker: { color: "#1f5fa8", size: 7 },
        name: "repetition",
        hovertemplate: `repetition %{customdata}: %{y:.7~g} ${unit}<extra></extra>`,
      },
      {
        type: "scatter",
        mode: "markers",
        x: reps.excludedIndex.map(at),
        y: reps.excludedIndex.map((i) => rawValues[i] ?? centre),
        customdata: reps.excludedIndex,
        text: reps.excludedReason,
        marker: { color: "#b00020", size: 9, symbol: "x" },
        name: "excluded",
        hovertemplate: "repetition %{customdata} excluded: %{text}<extra></extra>",
      },
    ];
  }, [reps, rawValues, result, axis, series.main, unit]);

  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 90, r: 24, t: 16, b: 56 },
      showlegend: true,
      legend: { orientation: "h", y: -0.25 },
      xaxis: {
        title: { text: axis.title },
        range: spanOf(axis.x),
        dtick: axis.time || rawValues.length > 30 ? undefined : 1,
        zeroline: false,
      },
      yaxis: {
        title: { text: unit ? `${what} (${unit})` : what },
        tickformat: series.main && unit === "nT/A" ? ".2f" : undefined,
        exponentformat: "none",
      },
    }),
    [axis, rawValues.length, unit, what, series.main],
  );

  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Per-repetition {series.quantity}</h3>
      <Plot
        data={data}
        layout={layout}
        height={340}
        label={`${what} of each repetition${unit ? ` in ${unit}` : ""} against ${axis.time ? "time" : "the repetition number"}`}
      />
      <figcaption>
        {reps.value.length} repetitions used
        {reps.excludedIndex.length > 0 && <>, {reps.excludedIndex.length} excluded</>};{" "}
        {series.main ? (
          <>the band is the result ± U (k={result.coverage_factor}).</>
        ) : (
          <>the dashed line is their mean.</>
        )}
      </figcaption>
    </figure>
  );
}

/** The x range that holds every point with half a step to spare on each side. */
function spanOf(x: readonly number[]): [number, number] {
  if (x.length === 0) return [-0.5, 0.5];
  const low = Math.min(...x);
  const high = Math.max(...x);
  const pad = x.length > 1 ? (high - low) / (x.length - 1) / 2 : 0.5;
  return [low - (pad || 0.5), high + (pad || 0.5)];
}

/** The residuals of the repetitions used about their mean: a small plot under each series. */
export function ResidualPlot({ result, series }: { result: Result; series: RepetitionSeries }) {
  const headingId = useId();
  const reps = useMemo(() => repetitionsOf(result.details, series.key), [result.details, series.key]);
  const residuals = useMemo(() => residualsOf(reps), [reps]);
  const axis = useMemo(() => repetitionAxis(result.details, series.values.length), [result.details, series.values.length]);
  const unit = series.unit;

  const data = useMemo<PlotData[]>(
    () => [
      {
        type: "scatter",
        mode: "lines",
        x: spanOf(axis.x),
        y: [0, 0],
        line: { color: "#5a6270", dash: "dot", width: 1 },
        hoverinfo: "skip",
        showlegend: false,
      },
      {
        type: "scatter",
        mode: "lines+markers",
        x: residuals.index.map((i) => axis.x[i] ?? i),
        y: residuals.residual,
        customdata: residuals.index,
        line: { color: "#1f5fa8", width: 1 },
        marker: { color: "#1f5fa8", size: 6 },
        name: "residual",
        hovertemplate: `repetition %{customdata}: %{y:.3~g} ${unit}<extra></extra>`,
      },
    ],
    [residuals, axis, unit],
  );
  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 90, r: 24, t: 8, b: 48 },
      showlegend: false,
      xaxis: { title: { text: axis.title }, range: spanOf(axis.x), zeroline: false },
      yaxis: { title: { text: unit ? `residual (${unit})` : "residual" }, exponentformat: "none", zeroline: false },
    }),
    [axis, unit],
  );

  if (residuals.index.length < 2) return null;
  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Residuals of the {series.quantity}</h3>
      <Plot
        data={data}
        layout={layout}
        height={220}
        label={`Each repetition's ${series.quantity} minus their mean${unit ? `, in ${unit}` : ""}`}
      />
      <figcaption>Each repetition used minus the mean of the {residuals.index.length} used.</figcaption>
    </figure>
  );
}
