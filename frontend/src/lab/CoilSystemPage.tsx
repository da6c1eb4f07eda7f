import { useQuery } from "@tanstack/react-query";
import { useParams } from "react-router-dom";

import { formatPlain } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { StartRunForm } from "../runs/StartRunForm";
import { coilSystemQuery } from "./queries";

export function CoilSystemPage() {
  const id = Number(useParams().coilSystemId);
  const system = useQuery(coilSystemQuery(id));

  if (system.isPending) return <Loading what="the coil system" />;
  if (system.error) return <ErrorMessage error={system.error} title="Could not load the coil system" />;
  const { data } = system;

  return (
    <>
      <h1>{data.name}</h1>
      <p>
        <span className="muted">Kind:</span> {data.kind}
        {data.description && <> · {data.description}</>}
      </p>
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
                Maximum current (A)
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
                <td className="num">{formatPlain(axis.max_current_a, 4)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      </section>
      <StartRunForm coilSystem={data} />
    </>
  );
}
