/**
 * A value of each repetition (thesis Figs 20, 21, 24–26): the coil constant per repetition with
 * the result and its U (k=2) band, or any other `per_repetition_*` series of a result's details
 * with its mean.
 */
import { useId, useMemo } from "react";

import type { Schemas } from "../api/client";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { type RepetitionSeries, repetitionSeries } from "./resultDetails";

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
        <RepetitionPlot key={s.key} result={result} series={s} />
      ))}
    </>
  );
}

const mean = (values: number[]) => values.reduce((sum, v) => sum + v, 0) / values.length;

export function RepetitionPlot({ result, series }: { result: Result; series: RepetitionSeries }) {
  const headingId = useId();
  const reps = useMemo(() => repetitionsOf(result.details, series.key), [result.details, series.key]);
  const rawValues = series.values;
  const last = Math.max(rawValues.length - 1, 0);
  const unit = series.unit;
  const what = capitalised(series.quantity);

  const data = useMemo<PlotData[]>(() => {
    const x = [-0.5, last + 0.5];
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
        x: reps.index,
        y: reps.value,
        marker: { color: "#1f5fa8", size: 7 },
        name: "repetition",
        hovertemplate: `repetition %{x}: %{y:.4~g} ${unit}<extra></extra>`,
      },
      {
        type: "scatter",
        mode: "markers",
        x: reps.excludedIndex,
        y: reps.excludedIndex.map((i) => rawValues[i] ?? centre),
        text: reps.excludedReason,
        marker: { color: "#b00020", size: 9, symbol: "x" },
        name: "excluded",
        hovertemplate: "repetition %{x} excluded: %{text}<extra></extra>",
      },
    ];
  }, [reps, rawValues, result, last, series.main, unit]);

  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 90, r: 24, t: 16, b: 56 },
      showlegend: true,
      legend: { orientation: "h", y: -0.25 },
      xaxis: {
        title: { text: "Repetition" },
        range: [-0.5, Math.max(rawValues.length, 1) - 0.5],
        dtick: rawValues.length > 30 ? undefined : 1,
        zeroline: false,
      },
      yaxis: {
        title: { text: unit ? `${what} (${unit})` : what },
        tickformat: series.main && unit === "nT/A" ? ".2f" : undefined,
        exponentformat: "none",
      },
    }),
    [rawValues.length, unit, what, series.main],
  );

  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Per-repetition {series.quantity}</h3>
      <Plot
        data={data}
        layout={layout}
        height={340}
        label={`${what} of each repetition${unit ? ` in ${unit}` : ""}`}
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
