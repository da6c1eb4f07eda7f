import { describe, expect, it } from "vitest";

import { addressLines, amendmentRequest, certificateRequest, emptyCustomerForm } from "./certificateForm";
import type { Verification } from "./queries";
import { fileName, verdictOf, verifyHref } from "./verification";

const FOUND: Verification = {
  found: true,
  number: "GL-2026-000001",
  status: "valid",
  issued_at: "2026-12-14T10:00:00Z",
  message: "Certificate GL-2026-000001 is valid: issued by this laboratory and in force.",
  files: [],
};

describe("verdict", () => {
  it("names the status of a certificate found", () => {
    expect(verdictOf(FOUND)).toEqual({ tone: "valid", headline: "Valid" });
    expect(verdictOf({ ...FOUND, status: "revoked" })).toEqual({ tone: "revoked", headline: "Revoked" });
    expect(verdictOf({ ...FOUND, status: "amended", replaced_by_number: "GL-2026-000002" })).toEqual({
      tone: "amended",
      headline: "Amended, replaced by GL-2026-000002",
    });
  });

  it("tells an unknown file from an unknown number", () => {
    expect(verdictOf({ found: false, message: "no", number: "GL-X" }).headline).toBe("No such certificate");
    expect(verdictOf({ found: false, message: "no", uploaded_sha256: "ab".repeat(32) })).toEqual({
      tone: "unknown",
      headline: "Not issued by this laboratory",
    });
  });

  it("names the files and links the page of a number", () => {
    expect(fileName("dcc_xml")).toBe("DCC XML");
    expect(fileName("json_document")).toBe("JSON");
    expect(fileName("pdf")).toBe("PDF");
    expect(verifyHref("GL-2026-000001")).toBe("/verify?number=GL-2026-000001");
    expect(verifyHref("A B")).toBe("/verify?number=A%20B");
  });
});

describe("the certificate request of the form", () => {
  it("sends nothing when nothing was typed", () => {
    expect(certificateRequest(emptyCustomerForm)).toBeUndefined();
    expect(certificateRequest({ ...emptyCustomerForm, name: "  " })).toBeUndefined();
  });

  it("sends the customer with its address lines and the item", () => {
    expect(
      certificateRequest({
        name: " Observatory Niemegk ",
        address: "Lindenstraße 7\n\n  14823 Niemegk \r\nGermany",
        itemIdentification: "Helmholtz coil HC-1",
        itemManufacturer: "",
      }),
    ).toEqual({
      customer: { name: "Observatory Niemegk", address: ["Lindenstraße 7", "14823 Niemegk", "Germany"] },
      item_identification: "Helmholtz coil HC-1",
    });
    expect(addressLines(" \n ")).toEqual([]);
  });

  it("sends an address without a name for the server to refuse", () => {
    expect(certificateRequest({ ...emptyCustomerForm, address: "Street 1" })).toEqual({
      customer: { name: "", address: ["Street 1"] },
    });
  });

  it("puts the reason first in an amendment", () => {
    expect(amendmentRequest(" wrong customer ", { ...emptyCustomerForm, name: "PTB" })).toEqual({
      reason: "wrong customer",
      customer: { name: "PTB", address: [] },
    });
    expect(amendmentRequest("typo", emptyCustomerForm)).toEqual({ reason: "typo" });
  });
});
