/**
 * Enter a calibration certificate received for the instrument: who issued it, its number,
 * dates and calibrated values (each with its expanded uncertainty U and coverage factor k).
 * The instrument's due date becomes the certificate's (given, or the calibration date plus
 * the instrument's interval).
 */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, Fragment, useState } from "react";

import { fieldMessages, messageFor } from "../api/errors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { FieldError } from "../layout/FormFields";
import {
  certificateBody,
  type CertificateFormValues,
  defaultDueDate,
  newCertificateForm,
  newValueRow,
  type ValueRow,
} from "./certificateForm";
import { messagesUnder, plainMessage } from "./formErrors";
import { InputField } from "./InstrumentFields";
import { addCertificateMutation, type InstrumentDetail, instrumentKeys } from "./queries";

const MAX_VALUES = 200;

export function CertificateForm({ instrument }: { instrument: InstrumentDetail }) {
  const queryClient = useQueryClient();
  const [form, setForm] = useState<CertificateFormValues>(newCertificateForm);
  const [added, setAdded] = useState<string | null>(null);
  const set = (patch: Partial<CertificateFormValues>) => setForm((old) => ({ ...old, ...patch }));
  const add = useMutation({
    ...addCertificateMutation(instrument.id),
    onSuccess: (certificate) => {
      setAdded(`Certificate ${certificate.certificate_number} added; the instrument is due on ${certificate.due_date}.`);
      setForm(newCertificateForm());
      void queryClient.invalidateQueries({ queryKey: instrumentKeys.all });
    },
  });
  const messages = fieldMessages(add.error);
  const error = (field: string) => plainMessage(messageFor(messages, field));
  const derived = defaultDueDate(form.calibrationDate, instrument.calibration_interval_days);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setAdded(null);
    add.mutate(certificateBody(form));
  }

  return (
    <section aria-labelledby="add-certificate-heading" className="card">
      <h2 id="add-certificate-heading">Add a certificate received</h2>
      <form onSubmit={submit} noValidate className="form grid" aria-labelledby="add-certificate-heading">
        <InputField id="certificate-issuer" label="Issuer" value={form.issuer} onChange={(issuer) => set({ issuer })}
                    hint="the calibration laboratory, e.g. PTB" error={error("issuer")} />
        <InputField id="certificate-number" label="Certificate number" value={form.number}
                    onChange={(number) => set({ number })} error={error("certificate_number")} />
        <InputField id="certificate-calibration-date" label="Calibration date" type="date"
                    value={form.calibrationDate} onChange={(calibrationDate) => set({ calibrationDate })}
                    error={error("calibration_date")} />
        <InputField
          id="certificate-due-date"
          label="Due date (optional)"
          type="date"
          value={form.dueDate}
          onChange={(dueDate) => set({ dueDate })}
          hint={
            instrument.calibration_interval_days
              ? `Blank: the calibration date + ${instrument.calibration_interval_days} days${derived ? ` (${derived})` : ""}.`
              : "The instrument has no calibration interval: give the due date."
          }
          error={error("due_date")}
        />
        <ValueRows rows={form.values} onChange={(values) => set({ values })} messages={messages} />
        <div className="span">
          <ErrorMessage error={add.error} title="The certificate was not added" />
          {added && <p role="status" className="notice">{added}</p>}
          <button type="submit" disabled={add.isPending}>
            {add.isPending ? "Adding…" : "Add certificate"}
          </button>
        </div>
      </form>
    </section>
  );
}

function ValueRows(props: { rows: ValueRow[]; onChange: (rows: ValueRow[]) => void; messages: ReturnType<typeof fieldMessages> }) {
  const { rows } = props;
  const setCell = (i: number, patch: Partial<ValueRow>) =>
    props.onChange(rows.map((row, j) => (j === i ? { ...row, ...patch } : row)));
  const listError = plainMessage(props.messages["values"]);
  const cells: { key: keyof ValueRow; api: string; label: string; type: "text" | "number" }[] = [
    { key: "quantity", api: "quantity", label: "quantity", type: "text" },
    { key: "value", api: "value", label: "value", type: "number" },
    { key: "unit", api: "unit", label: "unit", type: "text" },
    { key: "expandedUncertainty", api: "expanded_uncertainty", label: "expanded uncertainty U", type: "number" },
    { key: "coverageFactor", api: "coverage_factor", label: "coverage factor k", type: "number" },
  ];
  return (
    <div className="span">
      <table className="combinations certificate-values">
        <caption>Calibrated values, each with its expanded uncertainty U and coverage factor k</caption>
        <thead>
          <tr>
            <th scope="col">#</th>
            <th scope="col">Quantity</th>
            <th scope="col">Value</th>
            <th scope="col">Unit</th>
            <th scope="col">U</th>
            <th scope="col">k</th>
            <th scope="col"><span className="visually-hidden">Remove</span></th>
          </tr>
        </thead>
        <tbody>
          {rows.map((row, i) => {
            const errors = messagesUnder(props.messages, `values.${i}`);
            const rowMessages = Object.entries(errors).map(([f, m]) => (f ? `${f}: ${plainMessage(m)}` : plainMessage(m)));
            return (
              <Fragment key={i}>
                <tr>
                  <th scope="row">{i + 1}</th>
                  {cells.map((c) => (
                    <td key={c.key}>
                      <input
                        type={c.type}
                        className={c.key === "quantity" ? undefined : "short"}
                        {...(c.type === "number" ? { inputMode: "decimal" as const, step: "any" } : {})}
                        value={row[c.key]}
                        aria-label={`Value ${i + 1}, ${c.label}`}
                        aria-invalid={errors[c.api] ? true : undefined}
                        onChange={(e) => setCell(i, { [c.key]: e.target.value })}
                      />
                    </td>
                  ))}
                  <td>
                    <button type="button" className="secondary small" aria-label={`Remove value ${i + 1}`}
                            onClick={() => props.onChange(rows.filter((_, j) => j !== i))}>
                      Remove
                    </button>
                  </td>
                </tr>
                {rowMessages.length > 0 && (
                  <tr className="row-error">
                    <td />
                    <td colSpan={6}>
                      <p className="field-error">Value {i + 1}: {rowMessages.join("; ")}</p>
                    </td>
                  </tr>
                )}
              </Fragment>
            );
          })}
        </tbody>
      </table>
      <button type="button" className="secondary" disabled={rows.length >= MAX_VALUES}
              onClick={() => props.onChange([...rows, newValueRow()])}>
        Add a value
      </button>
      <FieldError id="certificate-values" message={listError} />
    </div>
  );
}
