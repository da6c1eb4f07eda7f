/**
 * The overlap chart of one measurand, in the style of thesis Figs 22, 30 and 31: each
 * laboratory's value relative to the reference with its ±U (k = 2) bar, the reference's own
 * ±U (k = 2) band shaded behind; a bar that reaches into the band overlaps it.
 */
import { useId, useMemo } from "react";

import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { formatDetailNumber } from "../runs/resultDetails";
import { formatSigned, type OverlapPoint, overlapRange, type OverlapSeries } from "./overlap";

const COLOURS = { reference: "#1b1f24", ok: "#1f5fa8", bad: "#b00020" };

function trace(points: OverlapPoint[], name: string, color: string, unit: string): PlotData {
  return {
    type: "scatter",
    mode: "markers",
    name,
    x: points.map((p) => p.label),
    y: points.map((p) => p.difference),
    error_y: { type: "data", array: points.map((p) => p.expandedK2), visible: true, color, thickness: 2, width: 8 },
    marker: { color, size: 9, symbol: name === "reference" ? "diamond" : "circle" },
    customdata: points.map((p) => [
      formatDetailNumber(p.value),
      formatDetailNumber(p.expandedK2),
      p.normalisedError === null ? "—" : formatSigned(p.normalisedError),
      p.method,
    ]),
    hovertemplate:
      `%{x} (%{customdata[3]})<br>%{customdata[0]} ${unit}, U (k=2) = %{customdata[1]} ${unit}` +
      `<br>difference %{y:.4~g} ${unit}, E_n = %{customdata[2]}<extra></extra>`,
  };
}

export function OverlapChart({ series, unit }: { series: OverlapSeries; unit: string }) {
  const headingId = useId();
  const data = useMemo<PlotData[]>(() => {
    const reference = series.points.filter((p) => p.isReference);
    const ok = series.points.filter((p) => !p.isReference && p.satisfactory !== false);
    const bad = series.points.filter((p) => !p.isReference && p.satisfactory === false);
    return [
      ...(reference.length ? [trace(reference, "reference", COLOURS.reference, unit)] : []),
      ...(ok.length ? [trace(ok, series.hasReference ? "|E_n| ≤ 1" : "result", COLOURS.ok, unit)] : []),
      ...(bad.length ? [trace(bad, "|E_n| > 1", COLOURS.bad, unit)] : []),
    ];
  }, [series, unit]);

  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 80, r: 24, t: 16, b: 72 },
      showlegend: true,
      legend: { orientation: "h", y: -0.3 },
      xaxis: { type: "category", categoryorder: "array", categoryarray: series.points.map((p) => p.label) },
      yaxis: {
        title: { text: `${series.hasReference ? "value − reference" : "value − first entry"} (${unit})` },
        range: overlapRange(series),
        zeroline: false,
        exponentformat: "none",
      },
      shapes: [
        ...(series.band
          ? [
              {
                type: "rect" as const,
                xref: "paper" as const,
                x0: 0,
                x1: 1,
                yref: "y" as const,
                y0: series.band[0],
                y1: series.band[1],
                fillcolor: "rgba(29, 122, 53, 0.15)",
                line: { width: 0 },
                layer: "below" as const,
              },
            ]
          : []),
        {
          type: "line" as const,
          xref: "paper" as const,
          x0: 0,
          x1: 1,
          yref: "y" as const,
          y0: 0,
          y1: 0,
          line: { color: "#5a6270", width: 1, dash: "dash" as const },
        },
      ],
    }),
    [series, unit],
  );

  if (series.points.length === 0) return null;
  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Overlap chart: {series.measurand}</h3>
      <Plot
        data={data}
        layout={layout}
        height={320}
        label={`Each laboratory's ${series.measurand} relative to the ${series.hasReference ? "reference" : "first entry"} in ${unit}, with ±U (k=2) bars`}
      />
      <figcaption>
        {series.hasReference ? (
          <>
            Relative to the reference value {formatDetailNumber(series.origin)} {unit}; bars ±U (k = 2); the
            shaded band is the reference's ±U (k = 2).
          </>
        ) : (
          <>No reference entry: relative to the first entry, {formatDetailNumber(series.origin)} {unit}; bars ±U (k = 2).</>
        )}
      </figcaption>
    </figure>
  );
}
