/**
 * The time-record import's multipart body (POST /api/v1/runs/import): the files under
 * `files`, and the fields of RecordImportForm as text. Blank optional fields are left out, so
 * that the server's defaults hold; a blank drift limit is sent empty, which means "keep every
 * repetition". Pure.
 */
import type { Schemas } from "../api/client";

type ImportForm = Schemas["RecordImportForm"];

/** The form's text per field (the procedure is always a coil constant; the instruments are
 * chosen apart). */
export type ImportFields = Record<Exclude<keyof ImportForm, "procedure" | "instrument_ids">, string>;

/** The server's defaults, as the form starts (blank: computed or not used). */
export const IMPORT_DEFAULTS: Omit<ImportFields, "coil_system_id" | "axis"> = {
  current_a: "",
  dead_band_s: "3",
  drift_limit_nt: "20",
  shunt_ohm: "",
  max_gap_s: "1",
  level_tolerance_a: "",
  min_step_samples: "3",
};

/** Fields sent even when blank: blank has a meaning of its own there. */
const BLANK_MEANS_NONE: ReadonlySet<keyof ImportFields> = new Set(["drift_limit_nt"]);

export function importFormData(
  files: readonly File[],
  fields: ImportFields,
  instrumentIds: readonly number[] = [],
): FormData {
  const form = new FormData();
  for (const file of files) form.append("files", file, file.name);
  form.append("procedure", "coil_constant");
  for (const id of instrumentIds) form.append("instrument_ids", String(id));
  for (const [key, raw] of Object.entries(fields) as [keyof ImportFields, string][]) {
    const text = raw.trim();
    if (text !== "" || BLANK_MEANS_NONE.has(key)) form.append(key, text);
  }
  return form;
}
