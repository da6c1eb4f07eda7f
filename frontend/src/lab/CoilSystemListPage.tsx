import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { useListParams } from "../layout/useListParams";
import { kindLabel } from "./coilSystemForm";
import { coilSystemListQuery } from "./queries";

const PAGE = 50;

/** The coil systems, searched by name or description; search and page in the URL. */
export function CoilSystemListPage() {
  const { params, offset, set: setParam } = useListParams();
  const me = useQuery(meQuery());
  const q = params.get("q") ?? "";
  const systems = useQuery({ ...coilSystemListQuery(PAGE, offset, q), placeholderData: keepPreviousData });

  return (
    <>
      <h1>Coil systems</h1>
      {canOperate(me.data?.role) && (
        <p>
          <Link to="/coil-systems/new">Add a coil system</Link>
        </p>
      )}
      <ListToolbar label="Find coil systems">
        <SearchBox id="coil-system-search" label="Search" placeholder="name or description" value={q}
                   onSearch={(text) => setParam("q", text)} />
      </ListToolbar>
      {systems.isPending && <Loading what="coil systems" />}
      <ErrorMessage error={systems.error} title="Could not load the coil systems" />
      {systems.data && systems.data.items.length === 0 && (
        <p>{q ? `No coil system matches “${q}”.` : "No coil systems yet."}</p>
      )}
      {systems.data && systems.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Coil systems</caption>
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Kind</th>
              <th scope="col">Site</th>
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
                <td>{kindLabel(system.kind)}</td>
                <td>
                  {system.site_id !== null && system.site_id !== undefined ? (
                    <Link to={`/sites/${system.site_id}`}>{system.site_name ?? `site ${system.site_id}`}</Link>
                  ) : (
                    "—"
                  )}
                </td>
                <td>{system.axes.map((axis) => axis.name).join(", ")}</td>
                <td>{system.description}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {systems.data && (
        <ListControls total={systems.data.total} limit={PAGE} offset={offset}
                      onOffset={(o) => setParam("offset", String(o))} />
      )}
    </>
  );
}
