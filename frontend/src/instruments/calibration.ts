/**
 * Where an instrument stands with its calibration, as the server classifies it
 * (InstrumentRead.calibration_state, days_until_due) and as the lists show it.
 */
import type { Schemas } from "../api/client";

export type Instrument = Schemas["InstrumentRead"];
export type CalibrationState = Instrument["calibration_state"];
export type InstrumentKind = Schemas["InstrumentKind"];
export type InstrumentStatus = Schemas["InstrumentStatus"];

/** An instrument due within this many days (inclusive) is "due soon" (the contract's rule). */
export const DUE_SOON_DAYS = 30;

export const CALIBRATION_STATES: readonly CalibrationState[] = [
  "overdue",
  "due_soon",
  "in_calibration",
  "no_due_date",
  "not_active",
];

export const calibrationStateName: Record<CalibrationState, string> = {
  overdue: "Overdue",
  due_soon: "Due soon",
  in_calibration: "In calibration",
  no_due_date: "No due date",
  not_active: "Not active",
};

export const kindName: Record<InstrumentKind, string> = {
  overhauser: "Overhauser magnetometer",
  fluxgate: "Fluxgate magnetometer",
  current_source: "Current source",
  voltmeter: "Voltmeter",
  shunt: "Shunt",
  imu: "IMU",
};

export const statusName: Record<InstrumentStatus, string> = {
  active: "Active",
  sent_for_calibration: "Sent for calibration",
  out_of_service: "Out of service",
  retired: "Retired",
};

export const INSTRUMENT_KINDS = Object.keys(kindName) as InstrumentKind[];
export const INSTRUMENT_STATUSES = Object.keys(statusName) as InstrumentStatus[];

/**
 * The state from the status and the days until the due date (negative: overdue by that
 * many days), by the server's rule: only an active instrument is in or out of calibration;
 * it may be used up to and including its due day.
 */
export function classifyCalibration(status: InstrumentStatus, daysUntilDue: number | null): CalibrationState {
  if (status !== "active") return "not_active";
  if (daysUntilDue === null) return "no_due_date";
  if (daysUntilDue < 0) return "overdue";
  if (daysUntilDue <= DUE_SOON_DAYS) return "due_soon";
  return "in_calibration";
}

export type BadgeTone = "alert" | "warning" | "ok" | "neutral";

export interface CalibrationBadge {
  state: CalibrationState;
  tone: BadgeTone;
  /** The badge's text: "Overdue by 3 days", "Due in 10 days", "Due today", "In calibration". */
  label: string;
}

const days = (n: number) => (n === 1 ? "1 day" : `${n} days`);

/** "in 10 days", "today", "3 days ago": how far the due date is. */
export function describeDays(daysUntilDue: number): string {
  if (daysUntilDue === 0) return "today";
  return daysUntilDue > 0 ? `in ${days(daysUntilDue)}` : `${days(-daysUntilDue)} ago`;
}

/** "3 days overdue", "today", "in 10 days": the due date seen from today. */
export function describeDue(daysUntilDue: number): string {
  return daysUntilDue < 0 ? `${days(-daysUntilDue)} overdue` : describeDays(daysUntilDue);
}

/** The badge of an instrument's calibration state; `state` is the server's when it gave one. */
export function calibrationBadge(
  status: InstrumentStatus,
  daysUntilDue: number | null,
  state: CalibrationState = classifyCalibration(status, daysUntilDue),
): CalibrationBadge {
  switch (state) {
    case "overdue":
      return {
        state,
        tone: "alert",
        label: daysUntilDue === null ? "Overdue" : `Overdue by ${days(Math.max(1, -daysUntilDue))}`,
      };
    case "due_soon":
      return {
        state,
        tone: "warning",
        label: daysUntilDue === null ? "Due soon" : daysUntilDue === 0 ? "Due today" : `Due in ${days(daysUntilDue)}`,
      };
    case "in_calibration":
      return { state, tone: "ok", label: "In calibration" };
    case "no_due_date":
      return { state, tone: "neutral", label: "No due date" };
    case "not_active":
      return { state, tone: "neutral", label: `Not active (${statusName[status].toLowerCase()})` };
  }
}

/** "GEM Systems GSM-19 SIM-19001": how an instrument is named in lists and headings. */
export const instrumentLabel = (i: Pick<Instrument, "make" | "model" | "serial">): string =>
  `${i.make} ${i.model} ${i.serial}`;

/** The ISO date `days` after `isoDate` ("2026-01-31" + 30 → "2026-03-02"), in UTC. */
export function addDays(isoDate: string, daysToAdd: number): string {
  const ms = Date.parse(`${isoDate}T00:00:00Z`);
  if (Number.isNaN(ms) || !Number.isFinite(daysToAdd)) return "";
  return new Date(ms + daysToAdd * 86_400_000).toISOString().slice(0, 10);
}
