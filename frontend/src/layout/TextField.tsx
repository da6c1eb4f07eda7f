/** A labelled text input (or textarea) with an optional hint and the server's message: two cells of the form grid. */
import { FieldError } from "./FormFields";

export function TextField(props: {
  id: string;
  label: string;
  value: string;
  onChange: (value: string) => void;
  hint?: string | undefined;
  error?: string | undefined;
  multiline?: boolean;
  required?: boolean;
  type?: "text" | "datetime-local";
  step?: number;
}) {
  const hintId = `${props.id}-hint`;
  const described = [props.hint ? hintId : null, props.error ? `${props.id}-error` : null].filter(Boolean).join(" ");
  const common = {
    id: props.id,
    value: props.value,
    "aria-describedby": described || undefined,
    "aria-invalid": props.error ? true : undefined,
    "aria-required": props.required || undefined,
  };
  return (
    <>
      <label htmlFor={props.id}>{props.label}</label>
      <div>
        {props.multiline ? (
          <textarea {...common} rows={3} className="wide" onChange={(e) => props.onChange(e.target.value)} />
        ) : (
          <input
            {...common}
            type={props.type ?? "text"}
            step={props.step}
            className={props.type === "datetime-local" ? undefined : "wide"}
            onChange={(e) => props.onChange(e.target.value)}
          />
        )}
        {props.hint && <p id={hintId} className="hint">{props.hint}</p>}
        <FieldError id={props.id} message={props.error} />
      </div>
    </>
  );
}
