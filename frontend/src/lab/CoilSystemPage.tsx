import { useQuery } from "@tanstack/react-query";
import { Link, useParams } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatPlain } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { StartRunForm } from "../runs/StartRunForm";
import { describeGeometry, kindLabel } from "./coilSystemForm";
import { CoilSystemEditForm } from "./CoilSystemEditForm";
import { HomogeneityPanel } from "./HomogeneityPanel";
import { ParameterSetsPanel } from "./ParameterSetsPanel";
import { coilSystemQuery } from "./queries";

export function CoilSystemPage() {
  const id = Number(useParams().coilSystemId);
  const system = useQuery(coilSystemQuery(id));
  const me = useQuery(meQuery());

  if (system.isPending) return <Loading what="the coil system" />;
  if (system.error) return <ErrorMessage error={system.error} title="Could not load the coil system" />;
  const { data } = system;

  return (
    <>
      <p className="breadcrumb">
        <Link to="/coil-systems">Coil systems</Link>
      </p>
      <h1>{data.name}</h1>
      <dl className="facts">
        <dt>Kind</dt>
        <dd>{kindLabel(data.kind)}</dd>
        <dt>Geometry</dt>
        <dd>{describeGeometry(data.geometry) ?? "not recorded"}</dd>
        <dt>Site</dt>
        <dd>
          {data.site_id !== null && data.site_id !== undefined ? (
            <Link to={`/sites/${data.site_id}`}>{data.site_name ?? `site ${data.site_id}`}</Link>
          ) : (
            "none"
          )}
        </dd>
        {data.description && (
          <>
            <dt>Description</dt>
            <dd>{data.description}</dd>
          </>
        )}
      </dl>
      <section aria-labelledby="axes-heading">
        <h2 id="axes-heading">Axes</h2>
        <table>
          <thead>
            <tr>
              <th scope="col">Axis</th>
              <th scope="col">Orientation</th>
              <th scope="col" className="num">
                Approx. constant (nT/A)
              </th>
              <th scope="col" className="num">
                Resistance (Ω)
              </th>
              <th scope="col" className="num">
                Inductance (H)
              </th>
              <th scope="col" className="num">
                Maximum current (A)
              </th>
              <th scope="col" className="num">
                Maximum power (W)
              </th>
            </tr>
          </thead>
          <tbody>
            {data.axes.map((axis) => (
              <tr key={axis.id}>
                <th scope="row">{axis.name}</th>
                <td>{axis.orientation}</td>
                <td className="num">{formatPlain(axis.approx_constant_nt_per_a, 2)}</td>
                <td className="num">{formatPlain(axis.resistance_ohm, 3)}</td>
                <td className="num">{axis.inductance_h == null ? "—" : formatPlain(axis.inductance_h, 4)}</td>
                <td className="num">{formatPlain(axis.max_current_a, 4)}</td>
                <td className="num">{axis.max_power_w == null ? "—" : formatPlain(axis.max_power_w, 2)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      </section>
      <ParameterSetsPanel system={data} />
      <HomogeneityPanel system={data} />
      <StartRunForm coilSystem={data} />
      {/* keyed by version: after a save or a reload the form starts from the system as it is */}
      {canOperate(me.data?.role) && <CoilSystemEditForm key={data.version} system={data} />}
    </>
  );
}
