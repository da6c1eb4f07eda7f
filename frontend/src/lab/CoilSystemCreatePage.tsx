/** A new coil system: its kind and winding geometry (for the homogeneity map), its site and up to three axes. */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, useNavigate } from "react-router-dom";

import { type FieldMessages, fieldMessages, messageFor } from "../api/errors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { FieldError } from "../layout/FormFields";
import { TextField } from "../layout/TextField";
import {
  type AxisText,
  COIL_SYSTEM_KINDS,
  type CoilSystemFormValues,
  type CoilSystemKind,
  coilSystemCreateBody,
  initialCoilSystemForm,
  kindName,
  MAX_AXES,
  newAxis,
} from "./coilSystemForm";
import { GeometryFields, SiteSelect } from "./GeometryFields";
import { coilSystemKeys, type CoilSystemCreate, createCoilSystemMutation } from "./queries";

export function CoilSystemCreatePage() {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [values, setValues] = useState<CoilSystemFormValues>(initialCoilSystemForm);
  const set = (patch: Partial<CoilSystemFormValues>) => setValues((old) => ({ ...old, ...patch }));
  const create = useMutation({
    ...createCoilSystemMutation(),
    onSuccess: (system) => {
      void queryClient.invalidateQueries({ queryKey: coilSystemKeys.all });
      navigate(`/coil-systems/${system.id}`);
    },
  });
  const messages = fieldMessages(create.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(coilSystemCreateBody(values) as CoilSystemCreate);
  }

  return (
    <>
      <p className="breadcrumb">
        <Link to="/coil-systems">Coil systems</Link>
      </p>
      <h1>New coil system</h1>
      <section className="card" aria-label="New coil system">
        <form onSubmit={submit} noValidate className="form grid">
          <TextField id="coil-name" label="Name" value={values.name} required onChange={(name) => set({ name })}
                     error={messageFor(messages, "name")} />
          <label htmlFor="coil-kind">Kind</label>
          <div>
            <select id="coil-kind" className="wide" value={values.kind}
                    onChange={(e) => set({ kind: e.target.value as CoilSystemKind })}>
              {COIL_SYSTEM_KINDS.map((k) => (
                <option key={k} value={k}>
                  {kindName[k]}
                </option>
              ))}
            </select>
            <FieldError id="coil-kind" message={messageFor(messages, "kind")} />
          </div>
          <GeometryFields idPrefix="coil" kind={values.kind} value={values.geometry}
                          onChange={(geometry) => set({ geometry })} messages={messages} />
          <SiteSelect id="coil-site" value={values.siteId} onChange={(siteId) => set({ siteId })}
                      error={messageFor(messages, "site_id")} />
          <TextField id="coil-description" label="Description" value={values.description} multiline
                     onChange={(description) => set({ description })} error={messageFor(messages, "description")} />
          <AxisTable axes={values.axes} onChange={(axes) => set({ axes })} messages={messages} />
          <div className="span">
            <ErrorMessage error={create.error} title="The coil system was not created" />
            <button type="submit" disabled={create.isPending}>
              {create.isPending ? "Creating…" : "Create coil system"}
            </button>
          </div>
        </form>
      </section>
    </>
  );
}

const AXIS_COLUMNS: { key: keyof AxisText; field: string; label: string; size?: string }[] = [
  { key: "name", field: "name", label: "Axis", size: "tiny" },
  { key: "orientation", field: "orientation", label: "Orientation" },
  { key: "approxConstant", field: "approx_constant_nt_per_a", label: "Approx. constant (nT/A)" },
  { key: "resistance", field: "resistance_ohm", label: "Resistance (Ω)" },
  { key: "inductance", field: "inductance_h", label: "Inductance (H)" },
  { key: "maxCurrent", field: "max_current_a", label: "Max. current (A)" },
  { key: "maxPower", field: "max_power_w", label: "Max. power (W)" },
];

function AxisTable({ axes, onChange, messages }: { axes: AxisText[]; onChange: (axes: AxisText[]) => void; messages: FieldMessages }) {
  const setCell = (row: number, key: keyof AxisText, text: string) =>
    onChange(axes.map((axis, i) => (i === row ? { ...axis, [key]: text } : axis)));
  const listError = messages["axes"];
  return (
    <div className="span table-scroll">
      <table className="axes-input">
        <caption>Axes (up to {MAX_AXES}); inductance and maximum power are optional</caption>
        <thead>
          <tr>
            {AXIS_COLUMNS.map((c) => (
              <th key={c.key} scope="col">{c.label}</th>
            ))}
            <th scope="col"><span className="visually-hidden">Remove</span></th>
          </tr>
        </thead>
        <tbody>
          {axes.map((axis, i) => {
            const rowError = messageFor(messages, `axes.${i}`);
            return (
              <tr key={i}>
                {AXIS_COLUMNS.map((c) => {
                  const cellError = messageFor(messages, `axes.${i}.${c.field}`);
                  const text = c.key === "name" || c.key === "orientation";
                  return (
                    <td key={c.key}>
                      <input
                        type={text ? "text" : "number"}
                        inputMode={text ? undefined : "decimal"}
                        step={text ? undefined : "any"}
                        className={c.size ?? "narrow"}
                        value={axis[c.key]}
                        aria-label={`Axis ${i + 1}: ${c.label}`}
                        aria-invalid={cellError ? true : undefined}
                        onChange={(e) => setCell(i, c.key, e.target.value)}
                      />
                    </td>
                  );
                })}
                <td>
                  <button type="button" className="secondary small" aria-label={`Remove axis ${i + 1}`}
                          disabled={axes.length <= 1}
                          onClick={() => onChange(axes.filter((_, j) => j !== i))}>
                    Remove
                  </button>
                  {rowError && <p className="field-error">{rowError}</p>}
                </td>
              </tr>
            );
          })}
        </tbody>
      </table>
      <button type="button" className="secondary" disabled={axes.length >= MAX_AXES}
              onClick={() => onChange([...axes, newAxis(axes.length)])}>
        Add an axis
      </button>
      <FieldError id="coil-axes" message={listError} />
    </div>
  );
}
