import { describe, expect, it } from "vitest";

import { ApiError, fieldMessages } from "../api/errors";
import { messagesUnder, plainMessage } from "./formErrors";

describe("messagesUnder", () => {
  const error = new ApiError(422, "…", [
    { loc: ["body", "accuracy", 0, "ppm_of_reading", "ppm"], msg: "Input should be a valid number" },
    { loc: ["body", "accuracy", 1, "absolute", "unit"], msg: "String should have at least 1 character" },
    { loc: ["body", "accuracy", 1], msg: "Input tag 'x' found using 'kind' does not match" },
    { loc: ["body", "connection", "url", "url"], msg: "Value error, 'x' must start with one of socket://" },
    { loc: ["body", "make"], msg: "String should have at least 1 character" },
  ]);
  const messages = fieldMessages(error);

  it("finds each row's fields past the union's tag", () => {
    const tags = ["ppm_of_reading", "ppm_of_range", "absolute"];
    expect(messagesUnder(messages, "accuracy.0", tags)).toEqual({ ppm: "Input should be a valid number" });
    expect(messagesUnder(messages, "accuracy.1", tags)).toEqual({
      unit: "String should have at least 1 character",
      "": "Input tag 'x' found using 'kind' does not match",
    });
    expect(messagesUnder(messages, "accuracy.2", tags)).toEqual({});
  });

  it("finds the connection's fields under either shape", () => {
    const connection = messagesUnder(messages, "connection", ["serial", "url"]);
    expect(connection).toEqual({ url: "Value error, 'x' must start with one of socket://" });
    expect(plainMessage(connection["url"])).toBe("'x' must start with one of socket://");
  });
});
