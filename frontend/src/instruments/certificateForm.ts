/** The add-certificate form's text and the request body it makes (InstrumentCertificateCreate). */
import { addDays } from "./calibration";

export interface ValueRow {
  quantity: string;
  value: string;
  unit: string;
  expandedUncertainty: string;
  coverageFactor: string;
}

export interface CertificateFormValues {
  issuer: string;
  number: string;
  calibrationDate: string;
  dueDate: string;
  values: ValueRow[];
}

export const newValueRow = (): ValueRow => ({ quantity: "", value: "", unit: "", expandedUncertainty: "", coverageFactor: "2" });

export const newCertificateForm = (): CertificateFormValues => ({
  issuer: "",
  number: "",
  calibrationDate: "",
  dueDate: "",
  values: [newValueRow()],
});

const number = (text: string): number => (text.trim() === "" ? Number.NaN : Number(text));

export interface CertificateBody {
  issuer: string;
  certificate_number: string;
  calibration_date: string;
  due_date: string | null;
  values: { quantity: string; value: number; unit: string; expanded_uncertainty: number; coverage_factor: number }[];
}

/** The body: a blank due date is left to the server (calibration date + the interval). */
export function certificateBody(form: CertificateFormValues): CertificateBody {
  return {
    issuer: form.issuer.trim(),
    certificate_number: form.number.trim(),
    calibration_date: form.calibrationDate,
    due_date: form.dueDate || null,
    values: form.values.map((row) => ({
      quantity: row.quantity.trim(),
      value: number(row.value),
      unit: row.unit.trim(),
      expanded_uncertainty: number(row.expandedUncertainty),
      coverage_factor: number(row.coverageFactor),
    })),
  };
}

/** The due date the server will set when none is given, or null when it cannot be told. */
export function defaultDueDate(calibrationDate: string, intervalDays: number | null | undefined): string | null {
  if (!calibrationDate || !intervalDays) return null;
  return addDays(calibrationDate, intervalDays) || null;
}
