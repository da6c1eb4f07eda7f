/**
 * The procedures a run can be started with, as the start form needs them: what each
 * sequence is (the thesis's templates, drafted by the backend in `runs/plans.py`), how long
 * it is, and the request body built from the form's text. Pure: no React, no fetching.
 */
import type { Schemas } from "../api/client";
import { formatDuration, formatPlain } from "../format/quantity";
import type { RunCreate } from "./queries";

export type Procedure = RunCreate["procedure"];
type Axis = Schemas["CoilAxisRead"];
type Interlocks = Schemas["InterlockSettings"];

export const PROCEDURES: readonly Procedure[] = ["coil_constant", "orthogonality", "magnetometer", "ambient_survey"];

/** The tags of the run body's union: a validation error's location starts with one. */
export const PROCEDURE_TAGS: readonly string[] = PROCEDURES;

export const procedureName: Record<Procedure, string> = {
  coil_constant: "Coil constant",
  orthogonality: "Orthogonality of two axes",
  magnetometer: "Magnetometer calibration",
  ambient_survey: "Ambient survey",
};

/** One line on what the sequence is, from the thesis's tables. */
export const procedureSummary: Record<Procedure, string> = {
  coil_constant:
    "Each repetition records a zero, a +I and a −I step; a closing zero step ends the sequence.",
  orthogonality:
    "Thesis Tables 15–17: an opening zero step, then in each repetition every current combination " +
    "of the two axes — the four polarities (+,+), (+,−), (−,+), (−,−) of two magnitudes, or a list " +
    "of your own — followed by a zero step.",
  magnetometer:
    "Thesis Table 24: seven field vectors of ±B per axis on X, Y and Z (currents from the approximate " +
    "coil constants), an opening zero step and a zero step after each sequence; the ambient field is " +
    "not nulled.",
  ambient_survey:
    "All coils at 0 A: the site's ambient field recorded in windows; the peak-to-peak of each window " +
    "is the noise before a calibration (SCIENCE §5).",
};

/** The form's starting values per procedure (the backend's defaults, thesis values). */
export const procedureDefaults: Record<Procedure, { repetitions: string; dwell_s: string }> = {
  coil_constant: { repetitions: "20", dwell_s: "20" },
  orthogonality: { repetitions: "10", dwell_s: "50" },
  magnetometer: { repetitions: "12", dwell_s: "20" },
  ambient_survey: { repetitions: "12", dwell_s: "300" },
};

/** Table 24's sequence: seven excitations, each axis at 0 or ±B. */
export const MAGNETOMETER_EXCITATIONS = 7;
/** Orthogonality with two magnitudes: (+,+), (+,−), (−,+), (−,−). */
export const POLARITY_COMBINATIONS = 4;
/** The axes of a magnetometer calibration. */
export const MAGNETOMETER_AXES = ["X", "Y", "Z"] as const;

export interface SequenceLength {
  steps: number;
  /** station time at real-time speed, s */
  seconds: number;
}

/**
 * Number of steps and recorded time of a procedure's sequence, as `runs/plans.py` drafts it.
 * `combinations`: the orthogonality sequence's current combinations (4 for two magnitudes).
 * Unreadable input gives NaN.
 */
export function sequenceLength(
  procedure: Procedure,
  { repetitions, dwell_s, combinations = POLARITY_COMBINATIONS }: {
    repetitions: number;
    dwell_s: number;
    combinations?: number;
  },
): SequenceLength {
  const perProcedure: Record<Procedure, number> = {
    coil_constant: 3 * repetitions + 1, // zero, +I, −I per repetition; a closing zero
    orthogonality: 1 + repetitions * (combinations + 1), // opening zero; combinations and a zero
    magnetometer: 1 + repetitions * (MAGNETOMETER_EXCITATIONS + 1), // opening zero; 7 and a zero
    ambient_survey: repetitions, // one window per repetition
  };
  const steps = perProcedure[procedure];
  return { steps, seconds: steps * dwell_s };
}

/** The form's text as a number; blank or unreadable becomes NaN (sent as null: the server says why). */
export const toNumber = (text: string): number => (text.trim() === "" ? Number.NaN : Number(text));

export type InterlockText = Record<keyof Interlocks, string>;

/** The server's interlock defaults (`InterlockSettings`), as the form shows them. */
export const INTERLOCK_DEFAULTS: InterlockText = {
  min_quality: "50",
  disturbance_nt: "20",
  current_tolerance: "0.01",
  max_repeats: "3",
  hold_s: "20",
};

export type CurrentsMode = "polarities" | "combinations";

/** Everything the start form holds, as typed (text), for every procedure. */
export interface RunFormValues {
  procedure: Procedure;
  /** coil constant */
  axis: string;
  current: string;
  driftLimit: string;
  /** orthogonality */
  axes: [string, string];
  currents: [string, string];
  currentsMode: CurrentsMode;
  combinations: [string, string][];
  /** magnetometer, µT per axis */
  fieldUt: string;
  /** shared: repetitions (ambient survey: windows), dwell (ambient survey: window length) */
  repetitions: string;
  dwell: string;
  deadBand: string;
  interlocks: InterlockText;
}

/** The dead band sent with an ambient survey, which switches nothing (the server's default). */
const SURVEY_DEAD_BAND_S = 3;

export function initialValues(axes: readonly Pick<Axis, "name">[]): RunFormValues {
  const first = axes[0]?.name ?? "";
  const second = axes[1]?.name ?? first;
  return {
    procedure: "coil_constant",
    axis: first,
    current: "",
    driftLimit: "20",
    axes: [first, second],
    currents: ["", ""],
    currentsMode: "polarities",
    combinations: [],
    fieldUt: "25",
    repetitions: procedureDefaults.coil_constant.repetitions,
    dwell: procedureDefaults.coil_constant.dwell_s,
    deadBand: "3",
    interlocks: { ...INTERLOCK_DEFAULTS },
  };
}

/** The values with another procedure chosen: its own repetitions and dwell defaults. */
export function withProcedure(values: RunFormValues, procedure: Procedure): RunFormValues {
  if (procedure === values.procedure) return values;
  const defaults = procedureDefaults[procedure];
  return { ...values, procedure, repetitions: defaults.repetitions, dwell: defaults.dwell_s };
}

/**
 * The combinations a list starts with when the operator switches to one: the four polarities
 * of the magnitudes typed so far (blank cells when there are none).
 */
export function startingCombinations([a, b]: [string, string]): [string, string][] {
  const negate = (text: string) => (text.trim() === "" ? "" : String(-toNumber(text)));
  return [
    [a, b],
    [a, negate(b)],
    [negate(a), b],
    [negate(a), negate(b)],
  ];
}

/** How many current combinations the orthogonality sequence will step through. */
export const combinationCount = (values: RunFormValues): number =>
  values.currentsMode === "combinations" ? values.combinations.length : POLARITY_COMBINATIONS;

/** The length of the sequence the form describes. */
export const formSequenceLength = (values: RunFormValues): SequenceLength =>
  sequenceLength(values.procedure, {
    repetitions: toNumber(values.repetitions),
    dwell_s: toNumber(values.dwell),
    combinations: combinationCount(values),
  });

/** The interlocks to send: only when the operator changed one (else the server's defaults hold). */
export function interlocksOf(text: InterlockText): Interlocks | undefined {
  const keys = Object.keys(INTERLOCK_DEFAULTS) as (keyof Interlocks)[];
  if (keys.every((key) => text[key].trim() === INTERLOCK_DEFAULTS[key])) return undefined;
  return Object.fromEntries(keys.map((key) => [key, toNumber(text[key])])) as unknown as Interlocks;
}

/**
 * The body of POST /api/v1/runs for what the form holds. Numbers are sent as typed (NaN goes
 * as null): the server validates and its message says what is wrong.
 */
export function buildRunBody(values: RunFormValues, coilSystemId: number): RunCreate {
  const interlocks = interlocksOf(values.interlocks);
  const timing = {
    coil_system_id: coilSystemId,
    dwell_s: toNumber(values.dwell),
    dead_band_s: toNumber(values.deadBand),
    ...(interlocks ? { interlocks } : {}),
  };
  const repetitions = toNumber(values.repetitions);
  switch (values.procedure) {
    case "coil_constant":
      return {
        procedure: "coil_constant",
        ...timing,
        axis: values.axis,
        current_a: toNumber(values.current),
        repetitions,
        // blank: keep every repetition whatever the ambient does
        drift_limit_nt: values.driftLimit.trim() === "" ? null : toNumber(values.driftLimit),
      };
    case "orthogonality":
      return {
        procedure: "orthogonality",
        ...timing,
        axes: values.axes,
        ...(values.currentsMode === "combinations"
          ? { combinations_a: values.combinations.map(([a, b]): [number, number] => [toNumber(a), toNumber(b)]) }
          : { current_a: [toNumber(values.currents[0]), toNumber(values.currents[1])] as [number, number] }),
        repetitions,
      };
    case "magnetometer":
      return { procedure: "magnetometer", ...timing, field_ut: toNumber(values.fieldUt), repetitions };
    case "ambient_survey":
      return { procedure: "ambient_survey", ...timing, dead_band_s: SURVEY_DEAD_BAND_S, repetitions };
  }
}

/**
 * The largest coil field of the orthogonality sequence, nT, from the approximate constants with
 * the axes taken as orthogonal (as the server's range check does); null until it can be said.
 */
export function peakCoilFieldNt(values: RunFormValues, axes: readonly Axis[]): number | null {
  const [a, b] = values.axes.map((name) => axes.find((axis) => axis.name === name));
  if (!a || !b) return null;
  const pairs =
    values.currentsMode === "combinations"
      ? values.combinations.map(([x, y]) => [toNumber(x), toNumber(y)] as const)
      : [[toNumber(values.currents[0]), toNumber(values.currents[1])] as const];
  const fields = pairs
    .filter(([x, y]) => Number.isFinite(x) && Number.isFinite(y))
    .map(([x, y]) => Math.hypot(a.approx_constant_nt_per_a * x, b.approx_constant_nt_per_a * y));
  return fields.length > 0 ? Math.max(...fields) : null;
}

/** The magnetometer sequence's current per axis for ±field_ut, A (from the approximate constants). */
export function magnetometerCurrents(fieldUt: number, axes: readonly Axis[]): { axis: string; current_a: number }[] | null {
  const found = MAGNETOMETER_AXES.map((name) => axes.find((axis) => axis.name === name));
  if (!Number.isFinite(fieldUt) || found.some((axis) => !axis)) return null;
  return found.map((axis) => ({ axis: axis!.name, current_a: (fieldUt * 1000) / axis!.approx_constant_nt_per_a }));
}

const plainNumber = (value: unknown, unit: string, prefix = ""): string =>
  typeof value === "number" ? `${prefix}${formatPlain(value, 4)} ${unit}` : "—";

/**
 * What a run was started with, as label/value rows for its page (from RunRead.parameters,
 * whose keys are the procedure's body's). Keys missing from older runs show as "—".
 */
export function parameterFacts(
  procedure: Procedure,
  parameters: Readonly<Record<string, unknown>>,
): [label: string, value: string][] {
  const p = parameters;
  const count = typeof p["repetitions"] === "number" ? String(p["repetitions"]) : "—";
  const timing: [string, string][] = [
    ["Dwell per step", plainNumber(p["dwell_s"], "s")],
    ["Dead band", plainNumber(p["dead_band_s"], "s")],
  ];
  switch (procedure) {
    case "coil_constant":
      return [["Current", plainNumber(p["current_a"], "A", "±")], ["Repetitions", count], ...timing];
    case "orthogonality": {
      const axes = Array.isArray(p["axes"]) ? (p["axes"] as unknown[]).map(String) : [];
      const magnitudes = Array.isArray(p["current_a"]) ? (p["current_a"] as unknown[]) : null;
      const combinations = Array.isArray(p["combinations_a"]) ? (p["combinations_a"] as unknown[]) : null;
      const currents = magnitudes
        ? `${magnitudes.map((m, i) => `${axes[i] ?? `axis ${i + 1}`} ${plainNumber(m, "A", "±")}`).join(", ")}, all four polarities`
        : combinations
          ? `${combinations.length} combinations: ${combinations
              .map((c) => (Array.isArray(c) ? `(${c.map((v) => formatPlain(Number(v), 4)).join(", ")})` : "?"))
              .join(", ")} A`
          : "—";
      return [["Currents", currents], ["Repetitions", count], ...timing];
    }
    case "magnetometer":
      return [["Field per axis", plainNumber(p["field_ut"], "µT", "±")], ["Repetitions", count], ...timing];
    case "ambient_survey":
      return [
        ["Windows", count],
        ["Window length", typeof p["dwell_s"] === "number" ? formatDuration(p["dwell_s"]) : "—"],
      ];
  }
}

/** What the solver works out, for "Solving for …". */
export const solvedQuantity: Record<Procedure, string> = {
  coil_constant: "the coil constant",
  orthogonality: "the angle between the axes",
  magnetometer: "the magnetometer's parameters",
  ambient_survey: "the ambient noise",
};
