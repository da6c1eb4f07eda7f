import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link, useSearchParams } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { formatCoordinates, formatOptional } from "./format";
import { siteListQuery } from "./queries";

const PAGE = 50;

/** The sites where coil systems stand, with the ambient field in force at each; search and page in the URL. */
export function SiteListPage() {
  const [params, setParams] = useSearchParams();
  const me = useQuery(meQuery());
  const q = params.get("q") ?? "";
  const offset = Math.max(0, Number(params.get("offset")) || 0);
  const sites = useQuery({ ...siteListQuery(q, PAGE, offset), placeholderData: keepPreviousData });

  function setParam(key: "q" | "offset", value: string) {
    setParams(
      (old) => {
        const next = new URLSearchParams(old);
        if (value && value !== "0") next.set(key, value);
        else next.delete(key);
        if (key === "q") next.delete("offset");
        return next;
      },
      { replace: key === "q" },
    );
  }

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
