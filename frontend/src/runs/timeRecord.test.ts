import { describe, expect, it } from "vitest";

import {
  appendSamples,
  currentAxisOf,
  currentChannelsOf,
  emptyTimeRecord,
  latest,
  plottedChannels,
  type SampleLike,
} from "./timeRecord";

const sample = (id: number, channel: string, value: number, second: number): SampleLike => ({
  id,
  time: `2026-03-14T09:00:${String(second).padStart(2, "0")}.250000Z`,
  channel,
  value,
  step: 0,
});

describe("appendSamples", () => {
  it("splits samples into one series per channel with UTC epoch times", () => {
    const record = appendSamples(
      emptyTimeRecord,
      [
        sample(1, "field_nt", 50_000.5, 0),
        sample(2, "quality", 99, 0),
        sample(3, "current_a", 0.001, 0),
        sample(4, "field_nt", 50_001.5, 1),
      ],
      4,
    );
    expect(record.count).toBe(4);
    expect(record.nextAfterId).toBe(4);
    expect(Object.keys(record.channels).sort()).toEqual(["current_a", "field_nt", "quality"]);
    expect(record.channels["field_nt"]).toEqual({
      time_ms: [Date.UTC(2026, 2, 14, 9, 0, 0, 250), Date.UTC(2026, 2, 14, 9, 0, 1, 250)],
      value: [50_000.5, 50_001.5],
      step: [0, 0],
    });
  });

  it("appends without changing the record it was given", () => {
    const first = appendSamples(emptyTimeRecord, [sample(1, "field_nt", 1, 0)], 1);
    const second = appendSamples(
      first,
      [sample(2, "field_nt", 2, 1), sample(3, "current_a", 0.5, 1)],
      3,
    );
    expect(first.channels["field_nt"]!.value).toEqual([1]);
    expect(first.channels["current_a"]).toBeUndefined();
    expect(second.channels["field_nt"]!.value).toEqual([1, 2]);
    expect(second.count).toBe(3);
    expect(latest(second, "current_a")).toEqual({
      time_ms: Date.UTC(2026, 2, 14, 9, 0, 1, 250),
      value: 0.5,
    });
  });

  it("keeps the same record when a poll brings nothing new", () => {
    const first = appendSamples(emptyTimeRecord, [sample(1, "field_nt", 1, 0)], 1);
    expect(appendSamples(first, [], 1)).toBe(first);
    expect(latest(emptyTimeRecord, "field_nt")).toBeNull();
  });

  it("handles 10^4 samples quickly", () => {
    let record = emptyTimeRecord;
    const started = performance.now();
    for (let page = 0; page < 20; page++) {
      const items = Array.from({ length: 1000 }, (_, i) =>
        sample(page * 1000 + i + 1, i % 2 ? "current_a" : "field_nt", i, i % 60),
      );
      record = appendSamples(record, items, page * 1000 + 1000);
    }
    expect(record.count).toBe(20_000);
    expect(record.channels["field_nt"]!.value.length).toBe(10_000);
    expect(performance.now() - started).toBeLessThan(1000);
  });
});

describe("channel selection", () => {
  it("asks for the field, the single-axis current and one current per axis", () => {
    expect(plottedChannels()).toEqual(["field_nt", "current_a", "current_X_a", "current_Y_a", "current_Z_a"]);
    expect(plottedChannels(["X", "W"])).toEqual([
      "field_nt",
      "current_a",
      "current_X_a",
      "current_Y_a",
      "current_Z_a",
      "current_W_a",
    ]);
  });

  it("plots every current channel present, current_a first, then by axis", () => {
    const record = appendSamples(
      emptyTimeRecord,
      [
        sample(1, "field_nt", 50_000, 0),
        sample(2, "current_Y_a", 0.5, 0),
        sample(3, "current_X_a", -0.5, 0),
        sample(4, "quality", 99, 0),
        sample(5, "voltage_v", 0.1, 0),
      ],
      5,
    );
    expect(currentChannelsOf(record)).toEqual(["current_X_a", "current_Y_a"]);
    expect(currentAxisOf("current_X_a")).toBe("X");
    expect(currentAxisOf("current_a")).toBe("");
    expect(currentAxisOf("field_nt")).toBeNull();
  });

  it("keeps a current trace for a record without currents yet", () => {
    expect(currentChannelsOf(emptyTimeRecord)).toEqual(["current_a"]);
    const single = appendSamples(emptyTimeRecord, [sample(1, "current_a", 0.95, 0)], 1);
    expect(currentChannelsOf(single)).toEqual(["current_a"]);
  });
});
