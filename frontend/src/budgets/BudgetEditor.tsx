/**
 * Edit a budget's rows (the procedure fixes which rows there are): each row's uncertainty
 * (half-width, standard, expanded with k, or the instrument's accuracy specification as
 * read), its distribution, its estimate where it has one, and its note; in a template also
 * whether the value is resolved from its source or taken as entered. The type A row is the
 * solve's and is shown, not edited. Saving posts a new version (the caller's mutation); the
 * server's field messages are shown at the row they name ("rows.2.half_width").
 */
import { type FormEvent, useState } from "react";

import { type FieldMessages, fieldMessages, messageFor } from "../api/errors";
import { SaveError } from "../layout/SaveError";
import {
  type BudgetRowLike,
  describeAccuracy,
  describeSource,
  DISTRIBUTIONS,
  isTypeA,
  rowOfText,
  type RowText,
  rowTextOf,
  type Spec,
  specName,
} from "./budgetRows";

const ENTERED = "entered";

export function BudgetEditor(props: {
  idPrefix: string;
  rows: readonly BudgetRowLike[];
  /** a template: a row's source may be set to "entered" (or back to where it resolves from) */
  template?: boolean;
  saveLabel: string;
  pending: boolean;
  error: unknown;
  onSave: (rows: BudgetRowLike[], note: string) => void;
  onCancel: () => void;
  onReload: () => void;
}) {
  const [rows, setRows] = useState<RowText[]>(() => props.rows.map(rowTextOf));
  const [note, setNote] = useState("");
  const messages: FieldMessages = fieldMessages(props.error);
  const p = props.idPrefix;
  const setRow = (i: number, patch: Partial<RowText>) =>
    setRows((old) => old.map((row, j) => (j === i ? { ...row, ...patch } : row)));

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    props.onSave(
      rows.map((text) => rowOfText(text, { enteredWhenChanged: !props.template })),
      note.trim(),
    );
  }

  return (
    <form onSubmit={submit} noValidate className="form">
      <div className="table-scroll">
        <table className="budget-input">
          <caption>
            {props.template
              ? "The rows a new run's budget starts from; a row resolved from its source takes the run's value, this one if there is none"
              : "A row whose uncertainty you change is saved as entered by you"}
          </caption>
          <thead>
            <tr>
              <th scope="col">Quantity</th>
              <th scope="col">Distribution</th>
              <th scope="col">Stated as</th>
              <th scope="col">Uncertainty</th>
              <th scope="col">k</th>
              <th scope="col">Estimate</th>
              <th scope="col">Source</th>
              <th scope="col">Note</th>
            </tr>
          </thead>
          <tbody>
            {rows.map((row, i) => (
              <EditorRow key={row.key || i} p={p} i={i} row={row} template={props.template ?? false}
                         messages={messages} set={(patch) => setRow(i, patch)} />
            ))}
          </tbody>
        </table>
      </div>
      {messages["rows"] && <p className="field-error">{messages["rows"]}</p>}
      <div className="form grid">
        <label htmlFor={`${p}-note`}>Why this change</label>
        <div>
          <input id={`${p}-note`} className="wide" value={note} onChange={(e) => setNote(e.target.value)} />
        </div>
      </div>
      <SaveError error={props.error} title="Not saved" onReload={props.onReload} />
      <div className="actions">
        <button type="submit" disabled={props.pending}>
          {props.pending ? "Saving…" : props.saveLabel}
        </button>
        <button type="button" className="secondary" onClick={props.onCancel}>
          Cancel
        </button>
      </div>
    </form>
  );
}

function EditorRow(props: {
  p: string;
  i: number;
  row: RowText;
  template: boolean;
  messages: FieldMessages;
  set: (patch: Partial<RowText>) => void;
}) {
  const { p, i, row, template, messages, set } = props;
  const name = row.quantity || row.key;
  const rowError = messageFor(messages, `rows.${i}`);
  const invalid = (field: string) => (messageFor(messages, `rows.${i}.${field}`) ? true : undefined);
  const unit = row.unit ? ` (${row.unit})` : "";
  if (row.original && isTypeA(row.original)) {
    return (
      <tr>
        <th scope="row">{name}</th>
        <td colSpan={6} className="muted">type A, computed by the solve from the repetitions</td>
        <td>{rowError && <p className="field-error">{rowError}</p>}</td>
      </tr>
    );
  }
  const hasAccuracy = Array.isArray(row.original?.accuracy) && row.original!.accuracy!.length > 0;
  const specs: Spec[] = ["half_width", "standard_uncertainty", "expanded_uncertainty", ...(hasAccuracy ? ["accuracy" as const] : [])];
  const resolvedFrom = row.original?.source && row.original.source !== ENTERED ? row.original.source : null;
  return (
    <tr>
      <th scope="row">
        {name}
        {row.symbol && <span className="muted"> {row.symbol}</span>}
      </th>
      <td>
        <select value={row.distribution} aria-label={`${name}: distribution`} aria-invalid={invalid("distribution")}
                onChange={(e) => set({ distribution: e.target.value })}>
          {[...new Set([...DISTRIBUTIONS, row.distribution])].map((d) => (
            <option key={d} value={d}>{d}</option>
          ))}
        </select>
      </td>
      <td>
        <select value={row.spec} aria-label={`${name}: stated as`} onChange={(e) => set({ spec: e.target.value as Spec })}>
          {specs.map((s) => (
            <option key={s} value={s}>{specName[s]}</option>
          ))}
        </select>
      </td>
      <td>
        {row.spec === "accuracy" ? (
          <span>{describeAccuracy(row.original?.accuracy ?? [])}</span>
        ) : (
          <input id={`${p}-${i}-amount`} type="number" inputMode="decimal" step="any" min={0} className="narrow"
                 value={row.amount} aria-label={`${name}: uncertainty${unit}`}
                 aria-invalid={invalid(row.spec)} onChange={(e) => set({ amount: e.target.value })} />
        )}
      </td>
      <td>
        {row.spec === "expanded_uncertainty" ? (
          <input type="number" inputMode="decimal" step="any" min={0} className="tiny" value={row.coverageFactor}
                 aria-label={`${name}: coverage factor k`} aria-invalid={invalid("coverage_factor")}
                 onChange={(e) => set({ coverageFactor: e.target.value })} />
        ) : (
          <span className="muted">—</span>
        )}
      </td>
      <td>
        {row.hasValue ? (
          <input type="number" inputMode="decimal" step="any" className="narrow" value={row.value}
                 aria-label={`${name}: estimate${unit}`} aria-invalid={invalid("value")}
                 onChange={(e) => set({ value: e.target.value })} />
        ) : (
          <span className="muted">—</span>
        )}
      </td>
      <td>
        {template && resolvedFrom ? (
          <select value={row.source} aria-label={`${name}: source`} aria-invalid={invalid("source")}
                  onChange={(e) => set({ source: e.target.value })}>
            <option value={resolvedFrom}>{describeSource(resolvedFrom)}</option>
            <option value={ENTERED}>entered (this value)</option>
          </select>
        ) : (
          describeSource(row.source)
        )}
      </td>
      <td>
        <input id={`${p}-${i}-note`} value={row.note} aria-label={`${name}: note`}
               onChange={(e) => set({ note: e.target.value })} />
        {rowError && <p className="field-error">{rowError}</p>}
      </td>
    </tr>
  );
}
