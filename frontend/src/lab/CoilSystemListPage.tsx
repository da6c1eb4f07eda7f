import { useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { coilSystemListQuery } from "./queries";

export function CoilSystemListPage() {
  const systems = useQuery(coilSystemListQuery());

  return (
    <>
      <h1>Coil systems</h1>
      {systems.isPending && <Loading what="coil systems" />}
      <ErrorMessage error={systems.error} title="Could not load the coil systems" />
      {systems.data && systems.data.items.length === 0 && <p>No coil systems yet.</p>}
      {systems.data && systems.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Coil systems</caption>
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Kind</th>
              <th scope="col">Axes</th>
              <th scope="col">Description</th>
            </tr>
          </thead>
          <tbody>
            {systems.data.items.map((system) => (
              <tr key={system.id}>
                <td>
                  <Link to={`/coil-systems/${system.id}`}>{system.name}</Link>
                </td>
                <td>{system.kind}</td>
                <td>{system.axes.map((axis) => axis.name).join(", ")}</td>
                <td>{system.description}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {systems.data && systems.data.total > systems.data.items.length && (
        <p className="muted">
          Showing {systems.data.items.length} of {systems.data.total}.
        </p>
      )}
    </>
  );
}
