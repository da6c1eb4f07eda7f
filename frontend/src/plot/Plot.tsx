/**
 * A small typed wrapper around plotly.js: draws with Plotly.react whenever `data` or
 * `layout` change (Plotly diffs, so only what changed is recomputed) and purges on unmount.
 * Pass `layout.uirevision` to keep the user's zoom across updates. plotly.js (~5 MB) is
 * loaded on first use, so pages without plots do not wait for it.
 */
import type Plotly from "plotly.js-dist-min";
import { useEffect, useRef, useState } from "react";

export type PlotData = Partial<Plotly.PlotData>;
export type PlotLayout = Partial<Plotly.Layout>;

const CONFIG: Partial<Plotly.Config> = {
  responsive: true,
  displaylogo: false,
  modeBarButtonsToRemove: ["select2d", "lasso2d"],
  toImageButtonOptions: { format: "png", scale: 2 },
};

let plotly: Promise<typeof Plotly> | null = null;
const loadPlotly = () => (plotly ??= import("plotly.js-dist-min").then((m) => m.default));

export interface PlotProps {
  data: PlotData[];
  layout: PlotLayout;
  /** what the plot shows, for screen readers */
  label: string;
  height?: number;
}

export function Plot({ data, layout, label, height = 420 }: PlotProps) {
  const ref = useRef<HTMLDivElement>(null);
  const [lib, setLib] = useState<typeof Plotly | null>(null);
  const [loadError, setLoadError] = useState<string | null>(null);

  useEffect(() => {
    let active = true;
    loadPlotly().then(
      (p) => active && setLib(() => p),
      (e: unknown) => active && setLoadError(String(e)),
    );
    return () => {
      active = false;
    };
  }, []);

  useEffect(() => {
    const element = ref.current;
    if (!element || !lib) return;
    // Plotly writes computed ranges back into the layout it is given: give it a copy.
    void lib.react(element, data, { height, ...structuredClone(layout) }, CONFIG);
  }, [lib, data, layout, height]);

  useEffect(() => {
    const element = ref.current;
    return () => {
      if (element && lib) lib.purge(element);
    };
  }, [lib]);

  return (
    <>
      {loadError && (
        <p role="alert" className="alert">
          The plotting library could not be loaded: {loadError}
        </p>
      )}
      <div ref={ref} className="plot" role="group" aria-label={label} style={{ minHeight: height }} />
    </>
  );
}
