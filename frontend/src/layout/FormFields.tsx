/** Form cells shared by the app's forms: a labelled number input, the server's message at a field. */
import type { ReactNode } from "react";

/** aria-invalid and the link to the field's message, when there is one. */
export function invalidProps(id: string, message: string | undefined) {
  return message ? { "aria-invalid": true, "aria-describedby": `${id}-error` } : {};
}

/** The server's message about one field, next to it (the form's alert has the whole message). */
export function FieldError({ id, message }: { id: string; message: string | undefined }): ReactNode {
  if (!message) return null;
  return (
    <p id={`${id}-error`} className="field-error">
      {message}
    </p>
  );
}

/** A labelled decimal input with its unit, an optional hint and the server's message (two cells of the form grid). */
export function NumberField(props: {
  id: string;
  label: string;
  unit: string;
  value: string;
  onChange: (value: string) => void;
  hint?: string | undefined;
  error?: string | undefined;
  min?: number;
}) {
  const hintId = `${props.id}-hint`;
  const errorId = `${props.id}-error`;
  const described = [props.hint ? hintId : null, props.error ? errorId : null].filter(Boolean).join(" ");
  return (
    <>
      <label htmlFor={props.id}>{props.label}</label>
      <div>
        <input
          id={props.id}
          type="number"
          inputMode="decimal"
          step="any"
          min={props.min}
          value={props.value}
          onChange={(e) => props.onChange(e.target.value)}
          aria-describedby={described || undefined}
          aria-invalid={props.error ? true : undefined}
        />
        {props.unit && <span className="unit" aria-hidden="true">{props.unit}</span>}
        {props.hint && <p id={hintId} className="hint">{props.hint}</p>}
        <FieldError id={props.id} message={props.error} />
      </div>
    </>
  );
}
