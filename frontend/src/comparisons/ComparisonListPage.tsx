/** Inter-laboratory comparisons: our results against other laboratories', found by title. */
import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { useListParams } from "../layout/useListParams";
import { comparisonListQuery } from "./queries";

const PAGE = 50;

export function ComparisonListPage() {
  const { params, offset, set: set } = useListParams();
  const me = useQuery(meQuery());
  const q = params.get("q") ?? "";
  const comparisons = useQuery({ ...comparisonListQuery(q, PAGE, offset), placeholderData: keepPreviousData });

  return (
    <>
      <h1>Comparisons</h1>
      <p className="muted">
        Our results against other laboratories' (PTB's NMR, an observatory's caesium or theodolite calibration): the
        difference and E<sub>n</sub> at k = 2 of each, and the overlap of their uncertainty bands.
      </p>
      {canOperate(me.data?.role) && (
        <p>
          <Link to="/comparisons/new">New comparison</Link>
        </p>
      )}
      <ListToolbar label="Find comparisons">
        <SearchBox id="comparison-search" label="Search" placeholder="title" value={q} onSearch={(text) => set("q", text)} />
      </ListToolbar>
      {comparisons.isPending && <Loading what="comparisons" />}
      <ErrorMessage error={comparisons.error} title="Could not load the comparisons" />
      {comparisons.data && comparisons.data.items.length === 0 && (
        <p>{q ? "No comparison matches this search." : "No comparisons yet."}</p>
      )}
      {comparisons.data && comparisons.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Comparisons</caption>
          <thead>
            <tr>
              <th scope="col">Title</th>
              <th scope="col">Quantity</th>
              <th scope="col">Created (UTC)</th>
            </tr>
          </thead>
          <tbody>
            {comparisons.data.items.map((c) => (
              <tr key={c.id}>
                <td>
                  <Link to={`/comparisons/${c.id}`}>{c.title}</Link>
                </td>
                <td>
                  {c.quantity} ({c.unit})
                </td>
                <td className="nowrap">{formatUtc(c.created_at)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {comparisons.data && (
        <ListControls total={comparisons.data.total} limit={PAGE} offset={offset}
                      onOffset={(o) => set("offset", o ? String(o) : "")} />
      )}
    </>
  );
}
