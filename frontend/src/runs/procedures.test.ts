import { describe, expect, it } from "vitest";

import {
  buildRunBody,
  formSequenceLength,
  initialValues,
  interlocksOf,
  INTERLOCK_DEFAULTS,
  magnetometerCurrents,
  parameterFacts,
  peakCoilFieldNt,
  sequenceLength,
  startingCombinations,
  withProcedure,
} from "./procedures";

const axis = (id: number, name: string, constant: number) => ({
  id,
  name,
  orientation: name.toLowerCase(),
  approx_constant_nt_per_a: constant,
  resistance_ohm: 10,
  max_current_a: 1.2,
});
// the virtual lab's Braunbek coil, roughly
const AXES = [axis(1, "X", 46498), axis(2, "Y", 46800), axis(3, "Z", 47100)];

describe("sequenceLength", () => {
  it("counts a coil-constant sequence as in thesis Table 8: zero, +I, −I per repetition and a closing zero", () => {
    expect(sequenceLength("coil_constant", { repetitions: 20, dwell_s: 20 })).toEqual({ steps: 61, seconds: 1220 });
  });

  it("counts an orthogonality sequence: an opening zero, then the combinations and a zero per repetition", () => {
    // thesis: four combinations and a zero, 50 s each, 250 s per sequence
    expect(sequenceLength("orthogonality", { repetitions: 10, dwell_s: 50 })).toEqual({ steps: 51, seconds: 2550 });
    expect(sequenceLength("orthogonality", { repetitions: 2, dwell_s: 20, combinations: 6 })).toEqual({
      steps: 15,
      seconds: 300,
    });
  });

  it("counts a magnetometer sequence as in Table 24: seven excitations and a zero, after an opening zero", () => {
    expect(sequenceLength("magnetometer", { repetitions: 12, dwell_s: 20 })).toEqual({ steps: 97, seconds: 1940 });
  });

  it("counts an ambient survey as its windows", () => {
    expect(sequenceLength("ambient_survey", { repetitions: 12, dwell_s: 300 })).toEqual({ steps: 12, seconds: 3600 });
  });

  it("gives NaN for what cannot be read", () => {
    expect(sequenceLength("coil_constant", { repetitions: Number.NaN, dwell_s: 20 }).seconds).toBeNaN();
  });

  it("follows the form: the procedure's defaults and the number of listed combinations", () => {
    let values = withProcedure(initialValues(AXES), "orthogonality");
    expect(values.repetitions).toBe("10");
    expect(values.dwell).toBe("50");
    expect(formSequenceLength(values).steps).toBe(51);
    values = { ...values, currentsMode: "combinations", combinations: [["1", "0"], ["0", "1"], ["1", "1"]] };
    expect(formSequenceLength(values).steps).toBe(41);
    expect(withProcedure(values, "ambient_survey").dwell).toBe("300");
  });
});

describe("buildRunBody", () => {
  it("keeps today's coil-constant body: no interlocks unless changed, a blank drift limit as null", () => {
    const values = { ...initialValues(AXES), current: "0.95", driftLimit: "" };
    expect(buildRunBody(values, 7)).toEqual({
      procedure: "coil_constant",
      coil_system_id: 7,
      axis: "X",
      current_a: 0.95,
      repetitions: 20,
      dwell_s: 20,
      dead_band_s: 3,
      drift_limit_nt: null,
    });
  });

  it("sends two magnitudes for the four polarities, or the listed combinations", () => {
    const values = {
      ...withProcedure(initialValues(AXES), "orthogonality"),
      currents: ["0.5", "0.5"] as [string, string],
      repetitions: "2",
      dwell: "20",
    };
    expect(buildRunBody(values, 1)).toEqual({
      procedure: "orthogonality",
      coil_system_id: 1,
      axes: ["X", "Y"],
      current_a: [0.5, 0.5],
      repetitions: 2,
      dwell_s: 20,
      dead_band_s: 3,
    });
    const listed = buildRunBody(
      { ...values, axes: ["X", "Z"], currentsMode: "combinations", combinations: [["1", "-0.5"], ["", "0"], ["0", "1"]] },
      1,
    );
    expect(listed).toMatchObject({ axes: ["X", "Z"], combinations_a: [[1, -0.5], [Number.NaN, 0], [0, 1]] });
    expect(listed).not.toHaveProperty("current_a");
    // NaN goes as null: the server's message says which cell
    expect(JSON.parse(JSON.stringify(listed)).combinations_a[1]).toEqual([null, 0]);
  });

  it("builds the magnetometer and ambient-survey bodies", () => {
    const magnetometer = withProcedure(initialValues(AXES), "magnetometer");
    expect(buildRunBody({ ...magnetometer, fieldUt: "30" }, 2)).toEqual({
      procedure: "magnetometer",
      coil_system_id: 2,
      field_ut: 30,
      repetitions: 12,
      dwell_s: 20,
      dead_band_s: 3,
    });
    const survey = withProcedure(initialValues(AXES), "ambient_survey");
    expect(buildRunBody({ ...survey, repetitions: "6", dwell: "600" }, 2)).toEqual({
      procedure: "ambient_survey",
      coil_system_id: 2,
      repetitions: 6,
      dwell_s: 600,
      dead_band_s: 3,
    });
  });

  it("sends every interlock once one is changed", () => {
    expect(interlocksOf(INTERLOCK_DEFAULTS)).toBeUndefined();
    const changed = { ...INTERLOCK_DEFAULTS, hold_s: "5" };
    expect(interlocksOf(changed)).toEqual({
      min_quality: 50,
      disturbance_nt: 20,
      current_tolerance: 0.01,
      max_repeats: 3,
      hold_s: 5,
    });
    const values = { ...initialValues(AXES), current: "1", interlocks: changed };
    expect(buildRunBody(values, 1)).toHaveProperty("interlocks.hold_s", 5);
  });
});

describe("orthogonality and magnetometer hints", () => {
  it("starts a combination list from the four polarities of the magnitudes", () => {
    expect(startingCombinations(["0.5", "0.25"])).toEqual([
      ["0.5", "0.25"],
      ["0.5", "-0.25"],
      ["-0.5", "0.25"],
      ["-0.5", "-0.25"],
    ]);
    expect(startingCombinations(["", ""])).toEqual([["", ""], ["", ""], ["", ""], ["", ""]]);
  });

  it("predicts the largest coil field as the server's range check does", () => {
    const values = { ...withProcedure(initialValues(AXES), "orthogonality"), currents: ["1.2", "1.2"] as [string, string] };
    // 1.2 A on both: about 79 000 nT, which with 50 000 nT ambient could reach 129 000 nT
    expect(peakCoilFieldNt(values, AXES)).toBeCloseTo(Math.hypot(46498 * 1.2, 46800 * 1.2), 6);
    expect(peakCoilFieldNt({ ...values, currents: ["", ""] }, AXES)).toBeNull();
  });

  it("gives the magnetometer sequence's current per axis", () => {
    const currents = magnetometerCurrents(25, AXES)!;
    expect(currents.map((c) => c.axis)).toEqual(["X", "Y", "Z"]);
    expect(currents[0]!.current_a).toBeCloseTo(25_000 / 46498, 9);
    expect(magnetometerCurrents(25, AXES.slice(0, 2))).toBeNull();
  });
});

describe("parameterFacts", () => {
  it("says what each procedure was started with", () => {
    expect(parameterFacts("coil_constant", { current_a: 0.95, repetitions: 20, dwell_s: 20, dead_band_s: 3 })).toEqual([
      ["Current", "±0.95 A"],
      ["Repetitions", "20"],
      ["Dwell per step", "20 s"],
      ["Dead band", "3 s"],
    ]);
    expect(parameterFacts("orthogonality", { axes: ["X", "Y"], current_a: [0.5, 0.25], repetitions: 2 })[0]).toEqual([
      "Currents",
      "X ±0.5 A, Y ±0.25 A, all four polarities",
    ]);
    expect(parameterFacts("orthogonality", { axes: ["X", "Y"], combinations_a: [[1, 0], [0, 1], [1, 1]] })[0]).toEqual([
      "Currents",
      "3 combinations: (1, 0), (0, 1), (1, 1) A",
    ]);
    expect(parameterFacts("ambient_survey", { repetitions: 12, dwell_s: 300 })).toEqual([
      ["Windows", "12"],
      ["Window length", "5 min"],
    ]);
    expect(parameterFacts("magnetometer", {})[0]).toEqual(["Field per axis", "—"]);
  });
});
