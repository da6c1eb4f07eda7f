/**
 * The certificate's customer and item as typed in the issue and amend forms, and the request
 * bodies made from them (POST /runs/{id}/certificate, POST /certificates/{id}/amend). Blank
 * fields are left out, so the certificate keeps what the laboratory's records say. Pure.
 */
import type { AmendmentRequest, CertificateRequest } from "./queries";

export interface CustomerForm {
  name: string;
  /** one address line per line of the text area */
  address: string;
  itemIdentification: string;
  itemManufacturer: string;
}

export const emptyCustomerForm: CustomerForm = { name: "", address: "", itemIdentification: "", itemManufacturer: "" };

/** The address lines of the text area: trimmed, blank lines dropped. */
export const addressLines = (text: string): string[] =>
  text
    .split(/\r?\n/)
    .map((line) => line.trim())
    .filter(Boolean);

/**
 * The issue request of the form; undefined when nothing was typed. A customer is sent when a
 * name or an address is typed (an address without a name: the server says the name is missing).
 */
export function certificateRequest(form: CustomerForm): CertificateRequest | undefined {
  const body: CertificateRequest = {};
  const name = form.name.trim();
  const address = addressLines(form.address);
  if (name || address.length > 0) body.customer = { name, address };
  if (form.itemIdentification.trim()) body.item_identification = form.itemIdentification.trim();
  if (form.itemManufacturer.trim()) body.item_manufacturer = form.itemManufacturer.trim();
  return Object.keys(body).length > 0 ? body : undefined;
}

/** The amendment request: the reason (required by the server) and what changes. */
export function amendmentRequest(reason: string, form: CustomerForm): AmendmentRequest {
  return { reason: reason.trim(), ...certificateRequest(form) };
}
