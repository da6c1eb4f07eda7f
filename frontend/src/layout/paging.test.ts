import { describe, expect, it } from "vitest";

import { describeRange, pageRange } from "./paging";

describe("pageRange", () => {
  it("places the first page", () => {
    const range = pageRange(123, 50, 0);
    expect(range).toEqual({ first: 1, last: 50, total: 123, previous: null, next: 50 });
    expect(describeRange(range)).toBe("Showing 1–50 of 123");
  });

  it("places a middle and the last page", () => {
    expect(pageRange(123, 50, 50)).toEqual({ first: 51, last: 100, total: 123, previous: 0, next: 100 });
    const last = pageRange(123, 50, 100);
    expect(last).toEqual({ first: 101, last: 123, total: 123, previous: 50, next: null });
    expect(describeRange(last)).toBe("Showing 101–123 of 123");
  });

  it("has no pages to move to when everything fits", () => {
    expect(pageRange(50, 50, 0)).toMatchObject({ previous: null, next: null, last: 50 });
  });

  it("says an empty list plainly", () => {
    const range = pageRange(0, 50, 0);
    expect(range).toEqual({ first: 0, last: 0, total: 0, previous: null, next: null });
    expect(describeRange(range)).toBe("Showing 0 of 0");
  });

  it("steps back to 0, not below, from an odd offset", () => {
    expect(pageRange(123, 50, 20).previous).toBe(0);
  });

  it("keeps an offset past the end inside the list", () => {
    expect(pageRange(10, 50, 60)).toMatchObject({ first: 10, last: 10, previous: 10, next: null });
  });
});
