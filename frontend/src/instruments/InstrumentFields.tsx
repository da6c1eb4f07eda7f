/** Form cells of the instrument forms: text/date inputs, the connection, the accuracy terms. */
import type { FieldMessages } from "../api/errors";
import { FieldError, invalidProps } from "../layout/FormFields";
import {
  ACCURACY_KINDS,
  accuracyKindName,
  type AccuracyKind,
  type AccuracyRow,
  type Distribution,
  newAccuracyRow,
} from "./accuracy";
import { type ConnectionForm, type ConnectionMode, PARITY_NAME, type Parity } from "./connection";
import { messagesUnder, plainMessage } from "./formErrors";

/** A labelled input (two cells of the form grid) with an optional hint and the server's message. */
export function InputField(props: {
  id: string;
  label: string;
  value: string;
  onChange: (value: string) => void;
  type?: "text" | "date" | "number" | "url";
  hint?: string | undefined;
  error?: string | undefined;
  unit?: string;
  wide?: boolean;
}) {
  const hintId = `${props.id}-hint`;
  const described = [props.hint ? hintId : null, props.error ? `${props.id}-error` : null].filter(Boolean).join(" ");
  return (
    <>
      <label htmlFor={props.id}>{props.label}</label>
      <div>
        <input
          id={props.id}
          type={props.type ?? "text"}
          className={props.wide ? "wide" : undefined}
          {...(props.type === "number" ? { inputMode: "decimal" as const, step: "any" } : {})}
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

const CONNECTION_TAGS = ["serial", "url"];

/** How the station reaches the instrument: none yet, a serial port, or a URL. */
export function ConnectionFields(props: {
  idPrefix: string;
  value: ConnectionForm;
  onChange: (value: ConnectionForm) => void;
  messages: FieldMessages;
}) {
  const { value: form, idPrefix: id } = props;
  const set = (patch: Partial<ConnectionForm>) => props.onChange({ ...form, ...patch });
  const errors = messagesUnder(props.messages, "connection", CONNECTION_TAGS);
  const error = (field: string) => plainMessage(errors[field]);
  const modes: { mode: ConnectionMode; label: string }[] = [
    { mode: "none", label: "Not set" },
    { mode: "serial", label: "Serial port" },
    { mode: "url", label: "Network (URL)" },
  ];
  return (
    <>
      <span className="label" id={`${id}-mode-label`}>Connection</span>
      <div role="radiogroup" aria-labelledby={`${id}-mode-label`} className="choices">
        {modes.map((m) => (
          <label key={m.mode}>
            <input type="radio" name={`${id}-mode`} checked={form.mode === m.mode} onChange={() => set({ mode: m.mode })} />{" "}
            {m.label}
          </label>
        ))}
        <FieldError id={`${id}-mode`} message={error("")} />
      </div>
      {form.mode === "serial" && (
        <>
          <InputField id={`${id}-port`} label="Serial port" value={form.port} onChange={(port) => set({ port })}
                      hint="e.g. /dev/ttyUSB0 or COM3" error={error("port")} />
          <InputField id={`${id}-baudrate`} label="Baud rate" type="number" value={form.baudrate}
                      onChange={(baudrate) => set({ baudrate })} error={error("baudrate")} />
          <label htmlFor={`${id}-bytesize`}>Data bits</label>
          <div>
            <select id={`${id}-bytesize`} value={form.bytesize} onChange={(e) => set({ bytesize: e.target.value })}
                    {...invalidProps(`${id}-bytesize`, error("bytesize"))}>
              {["5", "6", "7", "8"].map((n) => <option key={n} value={n}>{n}</option>)}
            </select>
            <FieldError id={`${id}-bytesize`} message={error("bytesize")} />
          </div>
          <label htmlFor={`${id}-parity`}>Parity</label>
          <div>
            <select id={`${id}-parity`} value={form.parity} onChange={(e) => set({ parity: e.target.value as Parity })}>
              {(Object.keys(PARITY_NAME) as Parity[]).map((p) => <option key={p} value={p}>{PARITY_NAME[p]}</option>)}
            </select>
          </div>
          <label htmlFor={`${id}-stopbits`}>Stop bits</label>
          <div>
            <select id={`${id}-stopbits`} value={form.stopbits} onChange={(e) => set({ stopbits: e.target.value })}
                    {...invalidProps(`${id}-stopbits`, error("stopbits"))}>
              <option value="1">1</option>
              <option value="2">2</option>
            </select>
            <FieldError id={`${id}-stopbits`} message={error("stopbits")} />
          </div>
          <InputField id={`${id}-timeout`} label="Read timeout (s)" type="number" unit="s" value={form.timeout}
                      onChange={(timeout) => set({ timeout })} error={error("timeout_s")} />
        </>
      )}
      {form.mode === "url" && (
        <>
          <InputField id={`${id}-url`} label="URL" value={form.url} onChange={(url) => set({ url })} wide
                      hint="socket://host:port, rfc2217://host:port or modbus-tcp://host:port" error={error("url")} />
          <InputField id={`${id}-device`} label="Device id (optional)" type="number" value={form.deviceId}
                      onChange={(deviceId) => set({ deviceId })} hint="the Modbus unit id" error={error("device_id")} />
        </>
      )}
    </>
  );
}

/** The accuracy terms, one row each; their sum bounds one reading. */
export function AccuracyFields(props: {
  rows: readonly AccuracyRow[];
  onChange: (rows: AccuracyRow[]) => void;
  messages: FieldMessages;
}) {
  const { rows } = props;
  const setRow = (i: number, patch: Partial<AccuracyRow>) =>
    props.onChange(rows.map((row, j) => (j === i ? { ...row, ...patch } : row)));
  const listError = plainMessage(props.messages["accuracy"]);
  return (
    <div className="span">
      <div className="table-scroll">
        <table className="combinations accuracy-terms" aria-describedby={listError ? "accuracy-error" : undefined}>
          <caption>
            Accuracy specification: the bound of one reading is the sum of these terms (a
            rectangular half-width, or an expanded uncertainty U with its k)
          </caption>
          <thead>
            <tr>
              <th scope="col">Term</th>
              <th scope="col">Kind</th>
              <th scope="col">Amount</th>
              <th scope="col">Distribution</th>
              <th scope="col">Note</th>
              <th scope="col"><span className="visually-hidden">Remove</span></th>
            </tr>
          </thead>
          <tbody>
            {rows.map((row, i) => (
              <AccuracyRowCells key={i} index={i} row={row} set={(patch) => setRow(i, patch)}
                                remove={() => props.onChange(rows.filter((_, j) => j !== i))}
                                messages={props.messages} />
            ))}
          </tbody>
        </table>
      </div>
      {rows.length === 0 && <p className="hint">No accuracy terms: the accuracy is not specified.</p>}
      <div className="actions">
        {ACCURACY_KINDS.map((kind) => (
          <button key={kind} type="button" className="secondary" disabled={rows.length >= 20}
                  onClick={() => props.onChange([...rows, newAccuracyRow(kind)])}>
            Add a term: {accuracyKindName[kind]}
          </button>
        ))}
      </div>
      <FieldError id="accuracy" message={listError} />
    </div>
  );
}

const ACCURACY_TAGS = ACCURACY_KINDS as readonly string[];

function AccuracyRowCells(props: {
  index: number;
  row: AccuracyRow;
  set: (patch: Partial<AccuracyRow>) => void;
  remove: () => void;
  messages: FieldMessages;
}) {
  const { row, index: i, set } = props;
  const n = i + 1;
  const errors = messagesUnder(props.messages, `accuracy.${i}`, ACCURACY_TAGS);
  const error = (field: string) => plainMessage(errors[field]);
  const rowMessages = Object.entries(errors).map(([field, message]) => (field ? `${field}: ${plainMessage(message)}` : plainMessage(message)));
  const numberInput = (field: "ppm" | "range" | "value" | "coverageFactor", apiField: string, label: string) => (
    <input type="number" inputMode="decimal" step="any" value={row[field]} aria-label={`Term ${n}, ${label}`}
           aria-invalid={error(apiField) ? true : undefined} onChange={(e) => set({ [field]: e.target.value })} />
  );
  const unitInput = (
    <input type="text" className="unit-input" value={row.unit} aria-label={`Term ${n}, unit`}
           aria-invalid={error("unit") ? true : undefined} onChange={(e) => set({ unit: e.target.value })} />
  );
  return (
    <>
      <tr>
        <th scope="row">{n}</th>
        <td>
          <select value={row.kind} aria-label={`Term ${n}, kind`}
                  onChange={(e) => set({ kind: e.target.value as AccuracyKind })}>
            {ACCURACY_KINDS.map((k) => <option key={k} value={k}>{accuracyKindName[k]}</option>)}
          </select>
        </td>
        <td className="nowrap">
          {row.kind === "ppm_of_reading" && <>± {numberInput("ppm", "ppm", "ppm")} ppm of reading</>}
          {row.kind === "ppm_of_range" && (
            <>
              ± {numberInput("ppm", "ppm", "ppm")} ppm of the {numberInput("range", "range", "range")} {unitInput} range
          </>
          )}
          {row.kind === "absolute" && <>± {numberInput("value", "value", "value")} {unitInput}</>}
        </td>
        <td className="nowrap">
          <select value={row.distribution} aria-label={`Term ${n}, distribution`}
                  onChange={(e) => set({ distribution: e.target.value as Distribution })}>
            <option value="rectangular">rectangular (bound)</option>
            <option value="normal">normal (U with k)</option>
          </select>
          {row.distribution === "normal" && <> k = {numberInput("coverageFactor", "coverage_factor", "coverage factor k")}</>}
        </td>
        <td>
          <input type="text" className="note" value={row.note} aria-label={`Term ${n}, note`} onChange={(e) => set({ note: e.target.value })} />
        </td>
        <td>
          <button type="button" className="secondary small" aria-label={`Remove term ${n}`} onClick={props.remove}>
            Remove
          </button>
        </td>
      </tr>
      {rowMessages.length > 0 && (
        <tr className="row-error">
          <td />
          <td colSpan={5}>
            <p className="field-error">Term {n}: {rowMessages.join("; ")}</p>
          </td>
        </tr>
      )}
    </>
  );
}
