/**
 * Start a run on a coil system: a coil constant (thesis Table 8: zero, +I, −I, repeated), the
 * orthogonality of two axes (Tables 15–17), a magnetometer calibration (Table 24) or an
 * ambient survey. The server drafts and validates the sequence (axis maximum current,
 * magnetometer range, power); its 422 message is shown as it is, and next to the field it
 * names when it names one.
 */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { useNavigate } from "react-router-dom";

import type { Schemas } from "../api/client";
import { type FieldMessages, fieldMessages, messageFor } from "../api/errors";
import { formatDuration, formatPlain } from "../format/quantity";
import { InstrumentPicker } from "../instruments/InstrumentPicker";
import { ErrorMessage } from "../layout/ErrorMessage";
import { FieldError, invalidProps, NumberField } from "../layout/FormFields";
import {
  buildRunBody,
  formSequenceLength,
  initialValues,
  INTERLOCK_DEFAULTS,
  type InterlockText,
  magnetometerCurrents,
  peakCoilFieldNt,
  type Procedure,
  PROCEDURE_TAGS,
  procedureName,
  PROCEDURES,
  procedureSummary,
  type RunFormValues,
  startingCombinations,
  toNumber,
  withProcedure,
} from "./procedures";
import { runKeys, startRunMutation } from "./queries";

type CoilSystem = Schemas["CoilSystemRead"];
type Axis = Schemas["CoilAxisRead"];

/** The combination list's bounds (OrthogonalityRunCreate.combinations_a). */
const MIN_COMBINATIONS = 3;
const MAX_COMBINATIONS = 20;

export function StartRunForm({ coilSystem }: { coilSystem: CoilSystem }) {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [values, setValues] = useState<RunFormValues>(() => initialValues(coilSystem.axes));
  const [instrumentIds, setInstrumentIds] = useState<number[]>([]);
  const set = (patch: Partial<RunFormValues>) => setValues((old) => ({ ...old, ...patch }));

  const start = useMutation({
    ...startRunMutation(),
    onSuccess: (run) => {
      void queryClient.invalidateQueries({ queryKey: runKeys.all });
      queryClient.setQueryData(runKeys.detail(run.id), run);
      navigate(`/runs/${run.id}`);
    },
  });
  const messages = fieldMessages(start.error, PROCEDURE_TAGS);

  function chooseProcedure(procedure: Procedure) {
    start.reset(); // the last message was about the other procedure's fields
    setValues((old) => withProcedure(old, procedure));
  }

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    start.mutate({ ...buildRunBody(values, coilSystem.id), instrument_ids: instrumentIds });
  }

  const plan = formSequenceLength(values);
  const survey = values.procedure === "ambient_survey";

  return (
    <section aria-labelledby="start-run-heading" className="card">
      <h2 id="start-run-heading">Start a run</h2>
      {/* noValidate: the server's checks and messages are the ones that count */}
      <form onSubmit={submit} noValidate className="form grid">
        <label htmlFor="run-procedure">Procedure</label>
        <div>
          <select
            id="run-procedure"
            className="wide"
            value={values.procedure}
            onChange={(e) => chooseProcedure(e.target.value as Procedure)}
            aria-describedby="run-procedure-hint"
          >
            {PROCEDURES.map((p) => (
              <option key={p} value={p}>
                {procedureName[p]}
              </option>
            ))}
          </select>
          <p id="run-procedure-hint" className="hint">
            {procedureSummary[values.procedure]}
          </p>
        </div>

        {values.procedure === "coil_constant" && (
          <CoilConstantFields values={values} set={set} axes={coilSystem.axes} messages={messages} />
        )}
        {values.procedure === "orthogonality" && (
          <OrthogonalityFields values={values} set={set} axes={coilSystem.axes} messages={messages} />
        )}
        {values.procedure === "magnetometer" && (
          <MagnetometerFields values={values} set={set} axes={coilSystem.axes} messages={messages} />
        )}

        <label htmlFor="run-repetitions">{survey ? "Number of windows" : "Repetitions"}</label>
        <div>
          <input
            id="run-repetitions"
            type="number"
            inputMode="numeric"
            step={1}
            min={survey ? 1 : 2}
            value={values.repetitions}
            onChange={(e) => set({ repetitions: e.target.value })}
            {...invalidProps("run-repetitions", messageFor(messages, "repetitions"))}
          />
          <FieldError id="run-repetitions" message={messageFor(messages, "repetitions")} />
        </div>

        <NumberField
          id="run-dwell"
          label={survey ? "Window length (s)" : "Dwell per step (s)"}
          unit="s"
          value={values.dwell}
          onChange={(dwell) => set({ dwell })}
          error={messageFor(messages, "dwell_s")}
          hint={survey ? "Each window's peak-to-peak is one noise value; 60 s to 1 h." : undefined}
        />
        {!survey && (
          <NumberField id="run-dead-band" label="Dead band after each switch (s)" unit="s"
                       value={values.deadBand} onChange={(deadBand) => set({ deadBand })}
                       error={messageFor(messages, "dead_band_s")} />
        )}
        {values.procedure === "coil_constant" && (
          <NumberField id="run-drift-limit" label="Ambient drift limit (nT)" unit="nT"
                       value={values.driftLimit} onChange={(driftLimit) => set({ driftLimit })}
                       error={messageFor(messages, "drift_limit_nt")}
                       hint="A repetition whose ambient field varies by more than this is excluded, with the reason shown. Leave blank to keep every repetition." />
        )}

        <InterlockFields
          text={values.interlocks}
          onChange={(interlocks) => set({ interlocks })}
          messages={messages}
        />

        <InstrumentPicker
          id="run-instruments"
          selected={instrumentIds}
          onChange={setInstrumentIds}
          error={messageFor(messages, "instrument_ids")}
        />

        <p className="hint span" aria-live="polite">
          {Number.isFinite(plan.seconds) && plan.seconds > 0
            ? `${plan.steps} ${survey ? "windows" : "steps"}, ${formatDuration(plan.seconds)} of recording at real-time speed.`
            : "\u00a0"}
        </p>
        <div className="span">
          <ErrorMessage error={start.error} title="The run was not started" />
          <button type="submit" disabled={start.isPending}>
            {start.isPending ? "Starting…" : "Start run"}
          </button>
        </div>
      </form>
    </section>
  );
}

interface FieldsProps {
  values: RunFormValues;
  set: (patch: Partial<RunFormValues>) => void;
  axes: readonly Axis[];
  messages: FieldMessages;
}

/** Today's coil-constant fields: axis and current (its maximum and expected field as a hint). */
function CoilConstantFields({ values, set, axes, messages }: FieldsProps) {
  const axis = axes.find((a) => a.name === values.axis);
  const current = toNumber(values.current);
  const expectedField = axis && Number.isFinite(current) ? axis.approx_constant_nt_per_a * current : null;
  const currentError = messageFor(messages, "current_a");
  return (
    <>
      <label htmlFor="run-axis">Axis</label>
      <div>
        <select id="run-axis" value={values.axis} onChange={(e) => set({ axis: e.target.value })}
                {...invalidProps("run-axis", messageFor(messages, "axis"))}>
          <AxisOptions axes={axes} />
        </select>
        <FieldError id="run-axis" message={messageFor(messages, "axis")} />
      </div>

      <label htmlFor="run-current">Current (A)</label>
      <div>
        <input
          id="run-current"
          type="number"
          inputMode="decimal"
          step="any"
          min={0}
          value={values.current}
          onChange={(e) => set({ current: e.target.value })}
          aria-describedby={currentError ? "run-current-hint run-current-error" : "run-current-hint"}
          aria-invalid={currentError ? true : undefined}
        />
        <span className="unit" aria-hidden="true">A</span>
        <p id="run-current-hint" className="hint">
          {axis ? (
            <>
              Maximum current of axis {axis.name}: {formatPlain(axis.max_current_a, 4)} A
              {expectedField !== null && expectedField > 0 && (
                <> · coil field about {Math.round(expectedField)} nT</>
              )}
            </>
          ) : (
            "Choose an axis."
          )}
        </p>
        <FieldError id="run-current" message={currentError} />
      </div>
    </>
  );
}

/** Two axes, and two current magnitudes (four polarities) or a list of combinations. */
function OrthogonalityFields({ values, set, axes, messages }: FieldsProps) {
  const [nameA, nameB] = values.axes;
  const [axisA, axisB] = values.axes.map((name) => axes.find((a) => a.name === name));
  const setAxis = (index: 0 | 1, name: string) =>
    set({ axes: index === 0 ? [name, nameB] : [nameA, name] });
  const setCurrent = (index: 0 | 1, text: string) =>
    set({ currents: index === 0 ? [text, values.currents[1]] : [values.currents[0], text] });
  const chooseMode = (mode: RunFormValues["currentsMode"]) =>
    set({
      currentsMode: mode,
      combinations:
        mode === "combinations" && values.combinations.length === 0
          ? startingCombinations(values.currents)
          : values.combinations,
    });
  const peak = peakCoilFieldNt(values, axes);
  const axesError = messageFor(messages, "axes");
  const limits = [axisA, axisB]
    .filter((a): a is Axis => a !== undefined)
    .map((a) => `${a.name} ${formatPlain(a.max_current_a, 4)} A`)
    .join(", ");

  return (
    <>
      <label htmlFor="run-axis-a">First axis</label>
      <div>
        <select id="run-axis-a" value={nameA} onChange={(e) => setAxis(0, e.target.value)}
                {...invalidProps("run-axes", axesError)}>
          <AxisOptions axes={axes} />
        </select>
      </div>
      <label htmlFor="run-axis-b">Second axis</label>
      <div>
        <select id="run-axis-b" value={nameB} onChange={(e) => setAxis(1, e.target.value)}
                {...invalidProps("run-axes", axesError)}>
          <AxisOptions axes={axes} />
        </select>
        <FieldError id="run-axes" message={axesError} />
      </div>

      <span className="label" id="run-currents-mode-label">Currents</span>
      <div role="radiogroup" aria-labelledby="run-currents-mode-label" className="choices">
        <label>
          <input type="radio" name="run-currents-mode" checked={values.currentsMode === "polarities"}
                 onChange={() => chooseMode("polarities")} />{" "}
          Two magnitudes, all four polarities
        </label>
        <label>
          <input type="radio" name="run-currents-mode" checked={values.currentsMode === "combinations"}
                 onChange={() => chooseMode("combinations")} />{" "}
          A list of combinations
        </label>
      </div>

      {values.currentsMode === "polarities" ? (
        <>
          <NumberField id="run-current-a" label={`Current on ${nameA} (A)`} unit="A" min={0}
                       value={values.currents[0]} onChange={(text) => setCurrent(0, text)}
                       error={messageFor(messages, "current_a.0")} />
          <NumberField id="run-current-b" label={`Current on ${nameB} (A)`} unit="A" min={0}
                       value={values.currents[1]} onChange={(text) => setCurrent(1, text)}
                       error={[messages["current_a"], messageFor(messages, "current_a.1")]
                         .filter(Boolean).join("; ") || undefined} />
        </>
      ) : (
        <CombinationTable values={values} set={set} messages={messages} />
      )}

      <p className="hint span">
        {limits && <>Maximum current: {limits}</>}
        {peak !== null && peak > 0 && <> · coil field up to about {Math.round(peak)} nT</>}
      </p>
    </>
  );
}

/** The (I_a, I_b) combinations, one row each, 3 to 20 rows. */
function CombinationTable({ values, set, messages }: Omit<FieldsProps, "axes">) {
  const [nameA, nameB] = values.axes;
  const rows = values.combinations;
  const setCell = (row: number, column: 0 | 1, text: string) =>
    set({
      combinations: rows.map((pair, i) =>
        i !== row ? pair : column === 0 ? [text, pair[1]] : [pair[0], text],
      ),
    });
  const listError = messages["combinations_a"];
  return (
    <div className="span">
      <table className="combinations" aria-describedby={listError ? "run-combinations-error" : undefined}>
        <caption>Current combinations (A), stepped through in this order in every repetition</caption>
        <thead>
          <tr>
            <th scope="col">Step</th>
            <th scope="col">Current on {nameA} (A)</th>
            <th scope="col">Current on {nameB} (A)</th>
            <th scope="col"><span className="visually-hidden">Remove</span></th>
          </tr>
        </thead>
        <tbody>
          {rows.map(([a, b], i) => {
            const rowError = messageFor(messages, `combinations_a.${i}`);
            return (
              <tr key={i}>
                <th scope="row">{i + 1}</th>
                {([a, b] as const).map((text, column) => (
                  <td key={column}>
                    <input
                      type="number"
                      inputMode="decimal"
                      step="any"
                      value={text}
                      aria-label={`Combination ${i + 1}, current on ${column === 0 ? nameA : nameB} (A)`}
                      aria-invalid={rowError ? true : undefined}
                      onChange={(e) => setCell(i, column as 0 | 1, e.target.value)}
                    />
                  </td>
                ))}
                <td>
                  <button type="button" className="secondary small"
                          aria-label={`Remove combination ${i + 1}`}
                          disabled={rows.length <= MIN_COMBINATIONS}
                          onClick={() => set({ combinations: rows.filter((_, j) => j !== i) })}>
                    Remove
                  </button>
                  {rowError && <p className="field-error">{rowError}</p>}
                </td>
              </tr>
            );
          })}
        </tbody>
      </table>
      <button type="button" className="secondary" disabled={rows.length >= MAX_COMBINATIONS}
              onClick={() => set({ combinations: [...rows, ["", ""]] })}>
        Add a combination
      </button>
      <FieldError id="run-combinations" message={listError} />
    </div>
  );
}

/** The field per axis; the currents it takes on X, Y and Z as a hint. */
function MagnetometerFields({ values, set, axes, messages }: FieldsProps) {
  const currents = magnetometerCurrents(toNumber(values.fieldUt), axes);
  return (
    <NumberField
      id="run-field"
      label="Field per axis (µT)"
      unit="µT"
      min={0}
      value={values.fieldUt}
      onChange={(fieldUt) => set({ fieldUt })}
      error={messageFor(messages, "field_ut")}
      hint={
        currents
          ? `Currents about ${currents.map((c) => `±${formatPlain(c.current_a, 4)} A on ${c.axis}`).join(", ")}.`
          : "The sequence needs axes X, Y and Z."
      }
    />
  );
}

const INTERLOCK_FIELDS: { key: keyof InterlockText; label: string; unit: string; hint: string }[] = [
  { key: "min_quality", label: "Lowest magnetometer quality", unit: "",
    hint: "A reading of lower quality holds the step and repeats it (0–99)." },
  { key: "disturbance_nt", label: "Ambient disturbance limit (nT)", unit: "nT",
    hint: "A larger spread of a step's readings after its dead band holds the step and repeats it." },
  { key: "current_tolerance", label: "Coil current tolerance (fraction)", unit: "",
    hint: "Allowed |measured − commanded| as a fraction of the commanded current (plus 1 mA); beyond it the run stops." },
  { key: "max_repeats", label: "Repeats of one step before failing", unit: "",
    hint: "How often one step may be repeated before the run fails." },
  { key: "hold_s", label: "Hold before repeating a step (s)", unit: "s",
    hint: "Station seconds to wait before a step is repeated." },
];

/** The interlock settings, collapsed: the server's defaults suit most runs. */
function InterlockFields(props: {
  text: InterlockText;
  onChange: (text: InterlockText) => void;
  messages: FieldMessages;
}) {
  const changed = (Object.keys(INTERLOCK_DEFAULTS) as (keyof InterlockText)[]).some(
    (key) => props.text[key].trim() !== INTERLOCK_DEFAULTS[key],
  );
  const anyError = messageFor(props.messages, "interlocks") !== undefined;
  return (
    <details className="span advanced" open={anyError || undefined}>
      <summary>Advanced: interlocks{changed && " (changed)"}</summary>
      <div className="form grid">
        {INTERLOCK_FIELDS.map((f) => (
          <NumberField
            key={f.key}
            id={`run-interlock-${f.key}`}
            label={f.label}
            unit={f.unit}
            value={props.text[f.key]}
            onChange={(value) => props.onChange({ ...props.text, [f.key]: value })}
            error={messageFor(props.messages, `interlocks.${f.key}`)}
            hint={f.hint}
          />
        ))}
      </div>
    </details>
  );
}

function AxisOptions({ axes }: { axes: readonly Axis[] }) {
  return (
    <>
      {axes.map((a) => (
        <option key={a.id} value={a.name}>
          {a.name} ({a.orientation})
        </option>
      ))}
    </>
  );
}
