/** Which instruments a run may use: active and in calibration (the server refuses the rest). */
import type { CalibrationState, Instrument } from "./calibration";

const USABLE: ReadonlySet<CalibrationState> = new Set(["in_calibration", "due_soon"]);

export const isUsable = (instrument: Pick<Instrument, "status" | "calibration_state">): boolean =>
  instrument.status === "active" && USABLE.has(instrument.calibration_state);

/** Toggle ``id`` in a selection, keeping the order it was chosen in. */
export function toggled(selection: readonly number[], id: number): number[] {
  return selection.includes(id) ? selection.filter((x) => x !== id) : [...selection, id];
}
