/**
 * Start a coil-constant run (thesis Table 8: zero, +I, −I, repeated). The server validates
 * (axis maximum current, magnetometer range) and its 422 message is shown as it is.
 */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { useNavigate } from "react-router-dom";

import type { Schemas } from "../api/client";
import { formatDuration, formatPlain } from "../format/quantity";
import { ErrorMessage } from "../layout/ErrorMessage";
import { runKeys, startRunMutation } from "./queries";

type CoilSystem = Schemas["CoilSystemRead"];

const DEFAULTS = { repetitions: "20", dwell_s: "20", dead_band_s: "3", drift_limit_nt: "20" };

/** Number of steps and recorded time of a sequence (a closing zero step ends it). */
export function sequenceLength(repetitions: number, dwell_s: number): { steps: number; seconds: number } {
  const steps = 3 * repetitions + 1;
  return { steps, seconds: steps * dwell_s };
}

/** The form's text as a number; blank or unreadable becomes NaN (sent as null: the server says why). */
const toNumber = (text: string): number => (text.trim() === "" ? Number.NaN : Number(text));

export function StartRunForm({ coilSystem }: { coilSystem: CoilSystem }) {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [axisName, setAxisName] = useState(coilSystem.axes[0]?.name ?? "");
  const [current, setCurrent] = useState("");
  const [repetitions, setRepetitions] = useState(DEFAULTS.repetitions);
  const [dwell, setDwell] = useState(DEFAULTS.dwell_s);
  const [deadBand, setDeadBand] = useState(DEFAULTS.dead_band_s);
  const [driftLimit, setDriftLimit] = useState(DEFAULTS.drift_limit_nt);
  const axis = coilSystem.axes.find((a) => a.name === axisName);

  const start = useMutation({
    ...startRunMutation(),
    onSuccess: (run) => {
      void queryClient.invalidateQueries({ queryKey: runKeys.all });
      queryClient.setQueryData(runKeys.detail(run.id), run);
      navigate(`/runs/${run.id}`);
    },
  });

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    start.mutate({
      procedure: "coil_constant",
      coil_system_id: coilSystem.id,
      axis: axisName,
      current_a: toNumber(current),
      repetitions: toNumber(repetitions),
      dwell_s: toNumber(dwell),
      dead_band_s: toNumber(deadBand),
      // blank: keep every repetition whatever the ambient does
      drift_limit_nt: driftLimit.trim() === "" ? null : toNumber(driftLimit),
    });
  }

  const plan = sequenceLength(toNumber(repetitions), toNumber(dwell));
  const expectedField =
    axis && Number.isFinite(toNumber(current)) ? axis.approx_constant_nt_per_a * toNumber(current) : null;

  return (
    <section aria-labelledby="start-run-heading" className="card">
      <h2 id="start-run-heading">Start a coil-constant run</h2>
      <p className="muted">
        Each repetition records a zero, a +I and a −I step; a closing zero step ends the sequence.
      </p>
      {/* noValidate: the server's checks and messages are the ones that count */}
      <form onSubmit={submit} noValidate className="form grid">
        <label htmlFor="run-axis">Axis</label>
        <select id="run-axis" value={axisName} onChange={(e) => setAxisName(e.target.value)}>
          {coilSystem.axes.map((a) => (
            <option key={a.id} value={a.name}>
              {a.name} ({a.orientation})
            </option>
          ))}
        </select>

        <label htmlFor="run-current">Current (A)</label>
        <div>
          <input
            id="run-current"
            type="number"
            inputMode="decimal"
            step="any"
            min={0}
            value={current}
            onChange={(e) => setCurrent(e.target.value)}
            aria-describedby="run-current-hint"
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
        </div>

        <label htmlFor="run-repetitions">Repetitions</label>
        <div>
          <input
            id="run-repetitions"
            type="number"
            inputMode="numeric"
            step={1}
            min={2}
            value={repetitions}
            onChange={(e) => setRepetitions(e.target.value)}
          />
        </div>

        <NumberField id="run-dwell" label="Dwell per step (s)" unit="s" value={dwell}
                     onChange={setDwell} />
        <NumberField id="run-dead-band" label="Dead band after each switch (s)" unit="s"
                     value={deadBand} onChange={setDeadBand} />
        <NumberField id="run-drift-limit" label="Ambient drift limit (nT)" unit="nT"
                     value={driftLimit} onChange={setDriftLimit}
                     hint="A repetition whose ambient field varies by more than this is excluded, with the reason shown. Leave blank to keep every repetition." />

        <p className="hint span">
          {Number.isFinite(plan.seconds) && plan.seconds > 0
            ? `${plan.steps} steps, ${formatDuration(plan.seconds)} of recording at real-time speed.`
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

/** A labelled decimal input with its unit and an optional hint (two cells of the form grid). */
function NumberField(props: {
  id: string;
  label: string;
  unit: string;
  value: string;
  onChange: (value: string) => void;
  hint?: string;
}) {
  const hintId = `${props.id}-hint`;
  return (
    <>
      <label htmlFor={props.id}>{props.label}</label>
      <div>
        <input
          id={props.id}
          type="number"
          inputMode="decimal"
          step="any"
          value={props.value}
          onChange={(e) => props.onChange(e.target.value)}
          aria-describedby={props.hint ? hintId : undefined}
        />
        <span className="unit" aria-hidden="true">{props.unit}</span>
        {props.hint && <p id={hintId} className="hint">{props.hint}</p>}
      </div>
    </>
  );
}
