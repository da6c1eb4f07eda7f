import { describe, expect, it } from "vitest";

import { IMPORT_DEFAULTS, importFormData } from "./importForm";

describe("importFormData", () => {
  it("puts every file under `files` and leaves blank optional fields to the server's defaults", () => {
    const files = [
      new File(["time,field_nt\n"], "magnetometer.csv", { type: "text/csv" }),
      new File(["time,current_a\n"], "ammeter.csv", { type: "text/csv" }),
    ];
    const form = importFormData(files, {
      ...IMPORT_DEFAULTS,
      coil_system_id: "1",
      axis: "X",
      current_a: " 0.95 ",
      drift_limit_nt: "",
    });
    expect(form.getAll("files").map((f) => (f as File).name)).toEqual(["magnetometer.csv", "ammeter.csv"]);
    const fields = [...form.entries()].filter(([key]) => key !== "files");
    expect(Object.fromEntries(fields)).toEqual({
      procedure: "coil_constant",
      coil_system_id: "1",
      axis: "X",
      current_a: "0.95",
      dead_band_s: "3",
      drift_limit_nt: "", // blank: keep every repetition
      max_gap_s: "1",
      min_step_samples: "3",
    });
    expect(form.has("shunt_ohm")).toBe(false);
    expect(form.has("level_tolerance_a")).toBe(false);
  });

  it("sends each instrument used as a repeated instrument_ids field", () => {
    const form = importFormData([], { ...IMPORT_DEFAULTS, coil_system_id: "1", axis: "X", current_a: "1" }, [7, 12]);
    expect(form.getAll("instrument_ids")).toEqual(["7", "12"]);
    expect(importFormData([], { ...IMPORT_DEFAULTS, coil_system_id: "1", axis: "X", current_a: "1" }).has("instrument_ids")).toBe(false);
  });
});
