import { describe, expect, it } from "vitest";

import { ApiError, detailOf, errorMessage, unwrap } from "./errors";

describe("API errors", () => {
  it("shows the API's detail as it is", () => {
    const body = {
      detail: "current_a: 5.0 A is above the maximum current of axis X (1.2 A)",
    };
    expect(detailOf(body, 422)).toBe(body.detail);
  });

  it("joins FastAPI's own validation messages", () => {
    expect(detailOf({ detail: [{ msg: "field required" }, { msg: "not a number" }] }, 422)).toBe(
      "field required; not a number",
    );
  });

  it("falls back to the status", () => {
    expect(detailOf(undefined, 502, "Bad Gateway")).toBe("The server answered 502 Bad Gateway");
  });

  it("unwrap throws an ApiError with status, detail and errors", () => {
    const response = new Response(null, { status: 422 });
    const error = { detail: "axis: no axis Q", errors: [{ loc: ["axis"] }] };
    expect(() => unwrap({ error, response })).toThrow(ApiError);
    try {
      unwrap({ error, response });
    } catch (e) {
      expect(e).toMatchObject({ status: 422, message: "axis: no axis Q", errors: error.errors });
      expect(errorMessage(e)).toBe("axis: no axis Q");
    }
    expect(unwrap({ data: { id: 1 }, response: new Response("{}", { status: 200 }) })).toEqual({ id: 1 });
  });
});
