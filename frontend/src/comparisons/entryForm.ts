/**
 * The add-entry form of a comparison as typed, and the EntryCreate body made from it: numbers
 * parsed (text that is no number is sent as it is, for the server to name the field), blank
 * optional fields left out. Pure.
 */
import { optionalNumber } from "../format/numberText";
import type { EntryCreate } from "./queries";

export interface EntryForm {
  measurand: string;
  laboratory: string;
  method: string;
  value: string;
  expandedUncertainty: string;
  coverageFactor: string;
  isReference: boolean;
  runId: string;
  note: string;
}

export const emptyEntryForm: EntryForm = {
  measurand: "",
  laboratory: "",
  method: "",
  value: "",
  expandedUncertainty: "",
  coverageFactor: "2",
  isReference: false,
  runId: "",
  note: "",
};

export function entryBody(form: EntryForm): EntryCreate {
  const body: EntryCreate = {
    measurand: form.measurand.trim(),
    laboratory: form.laboratory.trim(),
    method: form.method.trim(),
    coverage_factor: 2,
    is_reference: form.isReference,
    note: form.note.trim(),
  };
  const value = optionalNumber(form.value);
  const expanded = optionalNumber(form.expandedUncertainty);
  const k = optionalNumber(form.coverageFactor);
  const runId = optionalNumber(form.runId);
  if (value !== undefined) body.value = value;
  if (expanded !== undefined) body.expanded_uncertainty = expanded;
  if (k !== undefined) body.coverage_factor = k;
  if (runId !== undefined) body.run_id = runId;
  return body;
}

export interface ComparisonForm {
  title: string;
  quantity: string;
  unit: string;
  description: string;
}

export const emptyComparisonForm: ComparisonForm = { title: "", quantity: "coil constant", unit: "nT/A", description: "" };

export const comparisonBody = (form: ComparisonForm) => ({
  title: form.title.trim(),
  quantity: form.quantity.trim(),
  unit: form.unit.trim(),
  description: form.description.trim(),
});
