import { calibrationBadge, type Instrument } from "./calibration";

/** The calibration state of an instrument as a badge: overdue, due soon, in calibration, … */
export function CalibrationBadge({ instrument }: { instrument: Pick<Instrument, "status" | "days_until_due" | "calibration_state"> }) {
  const badge = calibrationBadge(instrument.status, instrument.days_until_due ?? null, instrument.calibration_state);
  return <span className={`badge calibration-${badge.tone}`}>{badge.label}</span>;
}
