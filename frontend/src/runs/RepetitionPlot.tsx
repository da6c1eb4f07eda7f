/** Coil constant of each repetition (thesis Figs 20, 21), with the mean and its U (k=2) band. */
import { useId, useMemo } from "react";

import type { Schemas } from "../api/client";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";

type Result = Schemas["ResultRead"];

export interface Repetitions {
  index: number[];
  value: number[];
  excludedIndex: number[];
  excludedReason: string[];
}

/** The per-repetition values of a result's details, split into used and excluded. */
export function repetitionsOf(details: Result["details"]): Repetitions {
  const raw = Array.isArray(details["per_repetition_nt_per_a"])
    ? (details["per_repetition_nt_per_a"] as unknown[])
    : [];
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

export function RepetitionPlot({ result }: { result: Result }) {
  const headingId = useId();
  const reps = useMemo(() => repetitionsOf(result.details), [result.details]);
  const rawValues = useMemo(
    () => (result.details["per_repetition_nt_per_a"] as (number | null)[] | undefined) ?? [],
    [result.details],
  );
  const last = Math.max(rawValues.length - 1, 0);

  const data = useMemo<PlotData[]>(() => {
    const x = [-0.5, last + 0.5];
    const lo = result.value - result.expanded_uncertainty;
    const hi = result.value + result.expanded_uncertainty;
    return [
      {
        type: "scatter",
        mode: "lines",
        x: [...x, ...x.slice().reverse()],
        y: [lo, lo, hi, hi],
        fill: "toself",
        fillcolor: "rgba(31, 95, 168, 0.15)",
        line: { width: 0 },
        name: `U (k=${result.coverage_factor})`,
        hoverinfo: "skip",
      },
      {
        type: "scatter",
        mode: "lines",
        x,
        y: [result.value, result.value],
        line: { color: "#1f5fa8", dash: "dash", width: 1 },
        name: "mean",
        hoverinfo: "skip",
      },
      {
        type: "scatter",
        mode: "markers",
        x: reps.index,
        y: reps.value,
        marker: { color: "#1f5fa8", size: 7 },
        name: "repetition",
        hovertemplate: "repetition %{x}: %{y:.2f} nT/A<extra></extra>",
      },
      {
        type: "scatter",
        mode: "markers",
        x: reps.excludedIndex,
        y: reps.excludedIndex.map((i) => rawValues[i] ?? result.value),
        text: reps.excludedReason,
        marker: { color: "#b00020", size: 9, symbol: "x" },
        name: "excluded",
        hovertemplate: "repetition %{x} excluded: %{text}<extra></extra>",
      },
    ];
  }, [reps, rawValues, result, last]);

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
      yaxis: { title: { text: "Coil constant (nT/A)" }, tickformat: ".2f", exponentformat: "none" },
    }),
    [rawValues.length],
  );

  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Per-repetition coil constant</h3>
      <Plot data={data} layout={layout} height={340} label="Coil constant of each repetition in nT/A" />
      <figcaption>
        {reps.value.length} repetitions used
        {reps.excludedIndex.length > 0 && <>, {reps.excludedIndex.length} excluded</>}; the band is
        the mean ± U (k={result.coverage_factor}).
      </figcaption>
    </figure>
  );
}
