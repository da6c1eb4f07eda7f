/**
 * The Monte Carlo propagation of a result (JCGM 101): the histogram of the trials with both
 * 95 % coverage intervals — probabilistically symmetric and shortest — and the GUM interval as
 * vertical lines, and whether the GUM uncertainty was validated. Nothing without a Monte Carlo.
 */
import { useId, useMemo } from "react";

import type { Schemas } from "../api/client";
import { decimalsFor } from "../format/quantity";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { type Interval, monteCarloOf, verdictText, verticalLine } from "./monteCarlo";

type Result = Schemas["ResultRead"];

const LINES: { key: "interval" | "shortest" | "gumInterval"; name: string; color: string; dash: string }[] = [
  { key: "interval", name: "95 % interval, probabilistically symmetric", color: "#b00020", dash: "solid" },
  { key: "shortest", name: "95 % interval, shortest", color: "#1d7a35", dash: "dash" },
  { key: "gumInterval", name: "GUM y ± U (95 %)", color: "#5a6270", dash: "dot" },
];

export function MonteCarloPlot({ result }: { result: Result }) {
  const headingId = useId();
  const mc = useMemo(() => monteCarloOf(result.details), [result.details]);
  const unit = result.unit;
  const decimals = decimalsFor(mc?.standardUncertainty ?? result.standard_uncertainty, 2);

  const data = useMemo<PlotData[]>(() => {
    if (!mc?.histogram) return [];
    const top = Math.max(...mc.histogram.counts) * 1.05;
    const lines: PlotData[] = [];
    for (const { key, name, color, dash } of LINES) {
      const interval: Interval | null = mc[key];
      if (!interval) continue;
      interval.forEach((x, i) =>
        lines.push({
          type: "scatter",
          mode: "lines",
          ...verticalLine(x, top),
          line: { color, dash: dash as "solid", width: 2 },
          name,
          legendgroup: key,
          showlegend: i === 0,
          hovertemplate: `${name}: %{x:.${decimals + 1}f} ${unit}<extra></extra>`,
        }),
      );
    }
    return [
      {
        type: "bar",
        x: mc.histogram.x,
        y: mc.histogram.counts,
        width: mc.histogram.width,
        marker: { color: "rgba(31, 95, 168, 0.45)", line: { color: "#1f5fa8", width: 0.5 } },
        name: "trials",
        hovertemplate: `%{x:.${decimals + 1}f} ${unit}: %{y} trials<extra></extra>`,
      },
      ...lines,
    ];
  }, [mc, unit, decimals]);

  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 70, r: 24, t: 16, b: 56 },
      bargap: 0,
      showlegend: true,
      legend: { orientation: "h", y: -0.3 },
      xaxis: { title: { text: `${result.quantity} (${unit})` }, tickformat: `.${decimals}f`, exponentformat: "none" },
      yaxis: { title: { text: "trials" }, rangemode: "tozero" },
    }),
    [result.quantity, unit, decimals],
  );

  if (!mc) return null;
  const f = (x: number | null) => (x === null ? "—" : x.toFixed(decimals + 1));
  const interval = (i: Interval | null) => (i ? `[${f(i[0])}, ${f(i[1])}] ${unit}` : "—");
  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h3 id={headingId}>Monte Carlo distribution of the {result.quantity}</h3>
      {mc.histogram && (
        <Plot data={data} layout={layout} height={320}
              label={`Histogram of the Monte Carlo trials of the ${result.quantity} in ${unit}, with the 95 % intervals`} />
      )}
      {mc.histogram && mc.outsideHistogram !== null && mc.outsideHistogram > 0 && (
        <p className="muted">
          The histogram spans the central 99.9 % of the trials; {mc.outsideHistogram} lie beyond it (they are
          in the intervals and the standard uncertainty).
        </p>
      )}
      <p className={mc.gumValidated === false ? "warning" : undefined}>{verdictText(mc)}</p>
      <dl className="facts">
        <dt>Trials (seed)</dt>
        <dd>
          {mc.trials ?? "—"} ({mc.seed ?? "—"})
        </dd>
        <dt>Mean, standard uncertainty</dt>
        <dd>
          {f(mc.mean)} {unit}, {f(mc.standardUncertainty)} {unit}
        </dd>
        <dt>95 % interval, probabilistically symmetric</dt>
        <dd>{interval(mc.interval)}</dd>
        <dt>95 % interval, shortest</dt>
        <dd>{interval(mc.shortest)}</dd>
        {mc.gumInterval && (
          <>
            <dt>GUM interval (95 %)</dt>
            <dd>{interval(mc.gumInterval)}</dd>
          </>
        )}
      </dl>
    </figure>
  );
}
