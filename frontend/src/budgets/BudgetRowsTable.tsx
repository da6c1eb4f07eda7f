/** A budget's rows as a table: what each is, its uncertainty as stated and as u, where it comes from. */
import { formatDetailNumber } from "../runs/resultDetails";
import {
  type BudgetRowLike,
  describeSource,
  describeUncertainty,
  formatSignificant,
  standardUncertaintyOf,
} from "./budgetRows";

export function BudgetRowsTable({ rows, caption }: { rows: readonly BudgetRowLike[]; caption: string }) {
  if (rows.length === 0) return <p className="muted">No rows.</p>;
  return (
    <table>
      <caption className="visually-hidden">{caption}</caption>
      <thead>
        <tr>
          <th scope="col">Quantity</th>
          <th scope="col">Symbol</th>
          <th scope="col">Estimate</th>
          <th scope="col">Uncertainty, distribution</th>
          <th scope="col" className="num">u</th>
          <th scope="col">Source</th>
          <th scope="col">Note</th>
        </tr>
      </thead>
      <tbody>
        {rows.map((row) => {
          const u = standardUncertaintyOf(row);
          return (
            <tr key={row.key}>
              <th scope="row">{row.quantity}</th>
              <td>{row.symbol}</td>
              <td className="nowrap">{typeof row.value === "number" ? `${formatDetailNumber(row.value)} ${row.unit ?? ""}` : "—"}</td>
              <td>{describeUncertainty(row)}</td>
              <td className="num nowrap">{u === null ? "—" : `${formatSignificant(u)} ${row.unit ?? ""}`}</td>
              <td>{describeSource(row.source)}</td>
              <td>{row.note}</td>
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}
