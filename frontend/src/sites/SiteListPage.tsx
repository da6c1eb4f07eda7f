import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { useListParams } from "../layout/useListParams";
import { formatCoordinates, formatOptional } from "./format";
import { siteListQuery } from "./queries";

const PAGE = 50;

/** The sites where coil systems stand, with the ambient field in force at each; search and page in the URL. */
export function SiteListPage() {
  const { params, offset, set: setParam } = useListParams();
  const me = useQuery(meQuery());
  const q = params.get("q") ?? "";
  const sites = useQuery({ ...siteListQuery(q, PAGE, offset), placeholderData: keepPreviousData });

  return (
    <>
      <h1>Sites</h1>
      {canOperate(me.data?.role) && (
        <p>
          <Link to="/sites/new">Add a site</Link>
        </p>
      )}
      <ListToolbar label="Find sites">
        <SearchBox id="site-search" label="Search" placeholder="name or location" value={q}
                   onSearch={(text) => setParam("q", text)} />
      </ListToolbar>
      {sites.isPending && <Loading what="sites" />}
      <ErrorMessage error={sites.error} title="Could not load the sites" />
      {sites.data && sites.data.items.length === 0 && (
        <p>{q ? `No site matches “${q}”.` : "No sites yet."}</p>
      )}
      {sites.data && sites.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Sites</caption>
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Location</th>
              <th scope="col">Coordinates</th>
              <th scope="col" className="num">Total field</th>
              <th scope="col" className="num">Noise p-p</th>
              <th scope="col">Surveyed</th>
            </tr>
          </thead>
          <tbody>
            {sites.data.items.map((site) => (
              <tr key={site.id}>
                <td>
                  <Link to={`/sites/${site.id}`}>{site.name}</Link>
                </td>
                <td>{site.location}</td>
                <td>{formatCoordinates(site)}</td>
                <td className="num">{formatOptional(site.ambient?.magnitude_nt, "nT", 1)}</td>
                <td className="num">{formatOptional(site.ambient?.noise_peak_to_peak_nt, "nT", 2)}</td>
                <td>{site.ambient ? formatUtc(site.ambient.measured_at) : "not yet"}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {sites.data && (
        <ListControls total={sites.data.total} limit={PAGE} offset={offset}
                      onOffset={(o) => setParam("offset", String(o))} />
      )}
    </>
  );
}
