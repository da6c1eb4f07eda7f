/**
 * The homogeneity map of a coil system with a geometry: the relative deviation (ppm) of the
 * field component along one of its axes, in a plane through the centre, with the 100 ppm
 * contour and the homogeneous radius. Problems are said in plain text (the page's alert is
 * the start form's).
 */
import { useQuery } from "@tanstack/react-query";
import { useId, useMemo, useState } from "react";

import { errorMessage } from "../api/errors";
import { formatPlain } from "../format/quantity";
import { Plot } from "../plot/Plot";
import { describeGeometry, geometrySize } from "./coilSystemForm";
import { CONTOUR_PPM, heatmapData, heatmapLayout, heatmapTraces, type Plane, PLANES } from "./homogeneity";
import { type CoilSystem, homogeneityMapQuery } from "./queries";

export function HomogeneityPanel({ system }: { system: CoilSystem }) {
  const headingId = useId();
  const [plane, setPlane] = useState<Plane>("xy");
  const hasGeometry = geometrySize(system.kind) !== null && describeGeometry(system.geometry) !== null;
  const map = useQuery({ ...homogeneityMapQuery(system.id, plane), enabled: hasGeometry });
  const shaped = useMemo(() => (map.data ? heatmapData(map.data) : null), [map.data]);
  const data = useMemo(() => (shaped && map.data ? heatmapTraces(shaped, map.data.plane) : []), [shaped, map.data]);
  const layout = useMemo(() => (shaped && map.data ? heatmapLayout(shaped, map.data.plane) : {}), [shaped, map.data]);

  return (
    <section aria-labelledby={headingId} className="card">
      <h2 id={headingId}>Homogeneity map</h2>
      {!hasGeometry ? (
        <p className="muted">
          No winding geometry is recorded for this coil system
          {geometrySize(system.kind) === null ? " (a custom system has none)" : ": enter it below to see the map"}.
        </p>
      ) : (
        <>
          <div className="form">
            <label htmlFor="homogeneity-plane">Plane</label>{" "}
            <select id="homogeneity-plane" value={plane} onChange={(e) => setPlane(e.target.value as Plane)}>
              {PLANES.map((p) => (
                <option key={p} value={p}>
                  {p} plane
                </option>
              ))}
            </select>
          </div>
          {map.isPending && <p className="muted">Computing the map…</p>}
          {map.error && <p className="muted">The map could not be computed: {errorMessage(map.error)}</p>}
          {map.data && shaped && (
            <figure className="figure" aria-label="Homogeneity map">
              <Plot data={data} layout={layout} height={480}
                    label={`Relative deviation in ppm of the ${map.data.axis} field component in the ${map.data.plane} plane`} />
              <figcaption>
                Colour: (B − B(0))/B(0) of the {map.data.axis} component, in ppm
                {shaped.saturated && <> (colours saturate at ±{formatPlain(shaped.zmax, 0)} ppm; the largest is {formatPlain(shaped.maxAbsPpm, 0)} ppm)</>}
                ; black line: ±{CONTOUR_PPM} ppm.{" "}
                {shaped.radius_mm !== null ? (
                  <strong>
                    Homogeneous radius {formatPlain(shaped.radius_mm, 1)} mm
                    {"homogeneous_tolerance_ppm" in map.data && typeof map.data.homogeneous_tolerance_ppm === "number"
                      ? ` (within ${formatPlain(map.data.homogeneous_tolerance_ppm, 1)} ppm)`
                      : ""}
                  </strong>
                ) : (
                  <>No homogeneous sphere.</>
                )}
                {shaped.radius_mm !== null && <> — the dashed circle.</>}
              </figcaption>
            </figure>
          )}
        </>
      )}
    </section>
  );
}
