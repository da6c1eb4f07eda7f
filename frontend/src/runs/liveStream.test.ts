import { createParser } from "eventsource-parser";
import { describe, expect, it } from "vitest";

import { parseLiveMessage, type LiveMessage } from "./liveStream";

/** The bytes FastAPI's EventSourceResponse writes for a ServerSentEvent. */
const STREAM =
  'event: samples\ndata: {"items":[{"id":7,"time":"2026-03-01T01:00:03Z","channel":"field_nt","value":49123.45,"step":0}],"next_after_id":7}\nid: 7:0\n\n' +
  'event: event\ndata: {"id":1,"time":"2026-03-01T01:00:04Z","kind":"paused","message":"paused by the operator","step":null,"repetition":0}\nid: 7:1\n\n' +
  ": ping\n\n" +
  'event: other\ndata: {}\n\n';

describe("live stream messages", () => {
  it("types samples and events and ignores comments and unknown kinds, in order", () => {
    const messages: LiveMessage[] = [];
    const ids: string[] = [];
    const parser = createParser({
      onEvent(message) {
        if (message.id) ids.push(message.id);
        const parsed = parseLiveMessage(message);
        if (parsed) messages.push(parsed);
      },
    });
    // split in the middle of a message: the parser must join the chunks
    parser.feed(STREAM.slice(0, 50));
    parser.feed(STREAM.slice(50));
    expect(messages.map((m) => m.kind)).toEqual(["samples", "event"]);
    const samples = messages[0];
    expect(samples?.kind === "samples" && samples.data.items[0]?.value).toBe(49123.45);
    expect(ids).toEqual(["7:0", "7:1"]);
  });
});
