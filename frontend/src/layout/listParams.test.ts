import { describe, expect, it } from "vitest";

import { offsetOf, oneOf, withParam } from "./listParams";

describe("withParam", () => {
  it("sets a filter and goes back to the first page", () => {
    const next = withParam(new URLSearchParams("q=gsm&offset=50"), "kind", "voltmeter");
    expect(next.toString()).toBe("q=gsm&kind=voltmeter");
  });
  it("drops a blank filter and a zero offset, keeps another page", () => {
    expect(withParam(new URLSearchParams("q=gsm&kind=x"), "kind", "").toString()).toBe("q=gsm");
    expect(withParam(new URLSearchParams("q=gsm&offset=50"), "offset", "0").toString()).toBe("q=gsm");
    expect(withParam(new URLSearchParams("q=gsm"), "offset", "100").toString()).toBe("q=gsm&offset=100");
  });
});

describe("offsetOf and oneOf", () => {
  it("read only what makes sense", () => {
    expect(offsetOf(new URLSearchParams("offset=-5"))).toBe(0);
    expect(offsetOf(new URLSearchParams("offset=abc"))).toBe(0);
    expect(offsetOf(new URLSearchParams("offset=50"))).toBe(50);
    expect(oneOf("valid", ["valid", "revoked"] as const)).toBe("valid");
    expect(oneOf("forged", ["valid", "revoked"] as const)).toBe("");
    expect(oneOf(null, ["valid"] as const)).toBe("");
  });
});
