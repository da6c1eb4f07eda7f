/**
 * The live time record of a run (thesis Fig. 16): total field and coil current vs UTC time.
 * A run on several axes records one current per axis (`current_X_a`, …): each is its own trace.
 */
import { useId, useMemo } from "react";

import { formatQuantity, formatUtc } from "../format/quantity";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { plotlyUtc } from "../plot/time";
import { currentAxisOf, currentChannelsOf, FIELD_CHANNEL, latest, type TimeRecord } from "./timeRecord";

const FIELD_COLOUR = "#1f5fa8";
const CURRENT_COLOUR = "#b5471b";
/** One colour per axis current, distinguishable from the field's blue. */
const AXIS_COLOURS: Record<string, string> = { X: "#b5471b", Y: "#2e7d32", Z: "#7b3fa0" };
const OTHER_COLOURS = ["#8d6e00", "#00838f", "#ad1457"];

function currentColour(axis: string, index: number): string {
  if (axis === "") return CURRENT_COLOUR;
  return AXIS_COLOURS[axis] ?? OTHER_COLOURS[index % OTHER_COLOURS.length]!;
}

function layoutFor(runId: number, legend: boolean): PlotLayout {
  return {
    uirevision: runId, // keep the user's zoom while points arrive
    margin: { l: 80, r: 24, t: 16, b: legend ? 80 : 56 },
    showlegend: legend,
    legend: { orientation: "h", y: -0.18 },
    hovermode: "x unified",
    xaxis: { type: "date", anchor: "y2", title: { text: "Time (UTC)" }, tickformat: "%H:%M:%S" },
    yaxis: {
      domain: [0.52, 1],
      title: { text: "Total field F (nT)" },
      tickformat: ".0f",
      exponentformat: "none",
      separatethousands: false,
      autorange: true,
    },
    yaxis2: {
      domain: [0, 0.44],
      title: { text: "Current I (A)" },
      autorange: true,
      zeroline: true,
    },
  };
}

/** "I" for the single-axis current, "I_X" for axis X's. */
const symbolOf = (axis: string) => (axis === "" ? "I" : `I_${axis}`);

export function TimeRecordPlot({ runId, record }: { runId: number; record: TimeRecord }) {
  const headingId = useId();
  const field = record.channels[FIELD_CHANNEL];
  const currentNames = currentChannelsOf(record);
  const currentKey = currentNames.join(",");
  const several = currentNames.length > 1;
  const layout = useMemo(() => layoutFor(runId, several), [runId, several]);

  const data = useMemo<PlotData[]>(() => {
    const currents = currentKey.split(",").map((channel, index): PlotData => {
      const axis = currentAxisOf(channel) ?? "";
      const series = record.channels[channel];
      return {
        type: "scatter",
        mode: "lines",
        name: axis === "" ? "Current" : `Current ${axis}`,
        x: (series?.time_ms ?? []).map(plotlyUtc),
        y: series?.value ?? [],
        xaxis: "x",
        yaxis: "y2",
        line: { color: currentColour(axis, index), width: 1, shape: "hv" },
        hovertemplate: `%{y:.4f} A<extra>${symbolOf(axis)}</extra>`,
      };
    });
    return [
      {
        type: "scatter",
        mode: "lines",
        name: "Total field",
        x: (field?.time_ms ?? []).map(plotlyUtc),
        y: field?.value ?? [],
        xaxis: "x",
        yaxis: "y",
        line: { color: FIELD_COLOUR, width: 1 },
        hovertemplate: "%{y:.1f} nT<extra>F</extra>",
      },
      ...currents,
    ];
    // appendSamples gives a new channels object whenever samples arrive
  }, [record.channels, field, currentKey]);

  const lastField = latest(record, FIELD_CHANNEL);
  const lastCurrents = currentNames
    .map((channel) => ({ axis: currentAxisOf(channel) ?? "", last: latest(record, channel) }))
    .filter((c) => c.last !== null);
  const nField = field?.value.length ?? 0;
  const nCurrent = currentNames.reduce((n, name) => n + (record.channels[name]?.value.length ?? 0), 0);
  const axes = currentNames.map((name) => currentAxisOf(name)).filter((axis) => axis);

  return (
    <figure className="figure" aria-labelledby={headingId}>
      <h2 id={headingId}>Time record</h2>
      <Plot
        data={data}
        layout={layout}
        label="Total field in nT and coil current in A against UTC time"
      />
      <figcaption>
        <span>
          {nField} field readings, {nCurrent} current readings
          {axes.length > 0 && <> (axes {axes.join(", ")})</>}
        </span>
        {lastField && (
          <>
            {" "}
            · latest: F = {formatQuantity(lastField.value, "nT", 1)}
            {lastCurrents.map(({ axis, last }) => (
              <span key={axis}>
                , {symbolOf(axis)} = {formatQuantity(last!.value, "A", 4)}
              </span>
            ))}{" "}
            at {formatUtc(new Date(lastField.time_ms).toISOString())}
          </>
        )}
      </figcaption>
    </figure>
  );
}
