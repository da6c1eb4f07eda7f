/** The live time record of a run (thesis Fig. 16): total field and coil current vs UTC time. */
import { useId, useMemo } from "react";

import { formatQuantity, formatUtc } from "../format/quantity";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { CURRENT_CHANNEL, FIELD_CHANNEL, latest, type TimeRecord } from "./timeRecord";

const FIELD_COLOUR = "#1f5fa8";
const CURRENT_COLOUR = "#b5471b";

function layoutFor(runId: number): PlotLayout {
  return {
    uirevision: runId, // keep the user's zoom while points arrive
    margin: { l: 80, r: 24, t: 16, b: 56 },
    showlegend: false,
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

export function TimeRecordPlot({ runId, record }: { runId: number; record: TimeRecord }) {
  const headingId = useId();
  const layout = useMemo(() => layoutFor(runId), [runId]);
  const field = record.channels[FIELD_CHANNEL];
  const current = record.channels[CURRENT_CHANNEL];

  const data = useMemo<PlotData[]>(
    () => [
      {
        type: "scatter",
        mode: "lines",
        name: "Total field",
        x: field?.time_ms ?? [],
        y: field?.value ?? [],
        xaxis: "x",
        yaxis: "y",
        line: { color: FIELD_COLOUR, width: 1 },
        hovertemplate: "%{y:.1f} nT<extra>F</extra>",
      },
      {
        type: "scatter",
        mode: "lines",
        name: "Current",
        x: current?.time_ms ?? [],
        y: current?.value ?? [],
        xaxis: "x",
        yaxis: "y2",
        line: { color: CURRENT_COLOUR, width: 1, shape: "hv" },
        hovertemplate: "%{y:.4f} A<extra>I</extra>",
      },
    ],
    [field, current],
  );

  const lastField = latest(record, FIELD_CHANNEL);
  const lastCurrent = latest(record, CURRENT_CHANNEL);
  const nField = field?.value.length ?? 0;
  const nCurrent = current?.value.length ?? 0;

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
        </span>
        {lastField && (
          <>
            {" "}
            · latest: F = {formatQuantity(lastField.value, "nT", 1)}
            {lastCurrent && <>, I = {formatQuantity(lastCurrent.value, "A", 4)}</>} at{" "}
            {formatUtc(new Date(lastField.time_ms).toISOString())}
          </>
        )}
      </figcaption>
    </figure>
  );
}
