/** The scalar and short-list entries of a result's `details`, whatever the procedure's solver put there. */
import { useId, useMemo } from "react";

import type { Schemas } from "../api/client";
import { detailRows } from "./resultDetails";

export function ResultDetailsTable({ result }: { result: Schemas["ResultRead"] }) {
  const headingId = useId();
  const rows = useMemo(() => detailRows(result.details), [result.details]);
  if (rows.length === 0) return null;
  return (
    <>
      <h3 id={headingId}>Details of the solution</h3>
      <table className="details-table" aria-labelledby={headingId}>
        <tbody>
          {rows.map((row) => (
            <tr key={row.key}>
              <th scope="row" title={row.key}>
                {row.label}
              </th>
              <td>
                {row.lines ? (
                  <ul className="plain">
                    {row.lines.map((line, i) => (
                      <li key={i}>{line}</li>
                    ))}
                  </ul>
                ) : (
                  row.value
                )}
              </td>
            </tr>
          ))}
        </tbody>
      </table>
    </>
  );
}
