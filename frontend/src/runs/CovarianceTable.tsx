/** The covariance and correlation matrices of a joint fit, when the result's details carry one. */
import { useMemo } from "react";

import type { Schemas } from "../api/client";
import { type CovarianceTable as Table, covariancesOf } from "./covariance";
import { formatDetailNumber, labelOf } from "./resultDetails";

export function CovarianceTables({ result }: { result: Schemas["ResultRead"] }) {
  const tables = useMemo(() => covariancesOf(result.details), [result.details]);
  return (
    <>
      {tables.map((table) => (
        <CovarianceTable key={table.key} table={table} />
      ))}
    </>
  );
}

function CovarianceTable({ table }: { table: Table }) {
  const label = labelOf(table.key);
  return (
    <div className="table-scroll">
      <h3>{label} and correlation</h3>
      <table className="matrix">
        <caption className="caption">
          Covariance (below and on the diagonal) and correlation coefficient (above the diagonal) of the parameters
        </caption>
        <thead>
          <tr>
            <td />
            {table.names.map((name) => (
              <th key={name} scope="col">
                {name}
              </th>
            ))}
          </tr>
        </thead>
        <tbody>
          {table.names.map((row, i) => (
            <tr key={row}>
              <th scope="row">{row}</th>
              {table.names.map((col, j) => {
                const r = table.correlation[i]![j];
                return (
                  <td key={col} className={j > i ? "num correlation" : "num"}>
                    {j > i ? (r === null || r === undefined ? "—" : r.toFixed(3)) : formatDetailNumber(table.covariance[i]![j]!)}
                  </td>
                );
              })}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
