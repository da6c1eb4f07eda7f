import { describe, expect, it } from "vitest";

import { ApiError, detailOf, errorMessage, fieldMessages, messageFor, unwrap } from "./errors";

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

describe("fieldMessages", () => {
  const TAGS = ["coil_constant", "orthogonality"];

  it("places validation messages at their fields, past the body and the union's tag", () => {
    const error = new ApiError(422, "orthogonality.current_a.1: Input should be a valid number; …", [
      { loc: ["body", "orthogonality", "current_a", 1], msg: "Input should be a valid number" },
      { loc: ["body", "orthogonality", "interlocks", "hold_s"], msg: "Input should be less than or equal to 3600" },
      { loc: ["body", "orthogonality"], msg: "Value error, axes: two different axes are needed, got ['X', 'X']" },
      { loc: ["body", "orthogonality", "dwell_s"], msg: "Input should be greater than or equal to 5" },
      { loc: ["body", "orthogonality", "dwell_s"], msg: "second message" },
    ]);
    const messages = fieldMessages(error, TAGS);
    expect(messages).toEqual({
      "current_a.1": "Input should be a valid number",
      "interlocks.hold_s": "Input should be less than or equal to 3600",
      axes: "two different axes are needed, got ['X', 'X']",
      dwell_s: "Input should be greater than or equal to 5; second message",
    });
    expect(messageFor(messages, "current_a")).toBe("Input should be a valid number");
    expect(messageFor(messages, "interlocks")).toBe("Input should be less than or equal to 3600");
    expect(messageFor(messages, "repetitions")).toBeUndefined();
  });

  it("reads the field at the start of the app's own 422 messages, and only there", () => {
    const named = new ApiError(422, "current_a: 5.0 A is above the maximum current of axis X (1.2 A)");
    expect(fieldMessages(named, TAGS)).toEqual({ current_a: "5.0 A is above the maximum current of axis X (1.2 A)" });
    const plan = new ApiError(422, "the sequence cannot run: step 2: the coil field … could reach 129000 nT");
    expect(fieldMessages(plan, TAGS)).toEqual({});
    expect(fieldMessages(new ApiError(409, "axis: busy"), TAGS)).toEqual({});
    expect(fieldMessages(new Error("axis: x"), TAGS)).toEqual({});
  });
});

