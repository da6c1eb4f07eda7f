/**
 * The instruments a run is measured with: they make its traceability (each one's
 * certificate in force is recorded) and its uncertainty budget (their specifications).
 * Only active instruments in calibration can be chosen; the others are shown, disabled,
 * with their state, so that nobody wonders where the standard went.
 */
import { useQuery } from "@tanstack/react-query";

import { ErrorMessage } from "../layout/ErrorMessage";
import { FieldError } from "../layout/FormFields";
import { CalibrationBadge } from "./CalibrationBadge";
import { kindName } from "./calibration";
import { instrumentListQuery } from "./queries";
import { isUsable, toggled } from "./usable";

export function InstrumentPicker(props: {
  id: string;
  selected: readonly number[];
  onChange: (ids: number[]) => void;
  error?: string | undefined;
  /** An imported record is checked against its own dates by the server, not today's. */
  recordedEarlier?: boolean;
}) {
  const instruments = useQuery(instrumentListQuery({ status: "active" }, 200, 0));
  return (
    <fieldset className="span instrument-picker" aria-describedby={`${props.id}-hint`}>
      <legend>Instruments used</legend>
      <p id={`${props.id}-hint`} className="hint">
        Their certificates in force are recorded with the run, and the uncertainty budget takes
        their specifications; without them the budget uses the template's defaults.
        {props.recordedEarlier && " Each must have been in calibration over the record's dates."}
      </p>
      <ErrorMessage error={instruments.error} title="Could not load the instruments" />
      {instruments.data?.items.length === 0 && <p className="muted">No active instruments.</p>}
      <ul className="plain">
        {instruments.data?.items.map((instrument) => {
          const usable = props.recordedEarlier || isUsable(instrument);
          const inputId = `${props.id}-${instrument.id}`;
          return (
            <li key={instrument.id}>
              <input
                id={inputId}
                type="checkbox"
                checked={props.selected.includes(instrument.id)}
                disabled={!usable}
                onChange={() => props.onChange(toggled(props.selected, instrument.id))}
              />{" "}
              <label htmlFor={inputId}>
                {instrument.make} {instrument.model} {instrument.serial} ({kindName[instrument.kind]})
              </label>{" "}
              <CalibrationBadge instrument={instrument} />
            </li>
          );
        })}
      </ul>
      <FieldError id={props.id} message={props.error} />
    </fieldset>
  );
}
