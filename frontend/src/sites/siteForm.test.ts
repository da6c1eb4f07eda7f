import { describe, expect, it } from "vitest";

import {
  emptySiteForm,
  isUnchanged,
  siteCreateBody,
  singleTimeRange,
  siteFormOf,
  sitePatchBody,
  surveyCreateBody,
  surveyPoints,
  utcFromInput,
  utcInputNow,
} from "./siteForm";

const site = {
  name: "Niemegk hut 2",
  location: "Niemegk, Brandenburg",
  latitude_deg: 52.07,
  longitude_deg: 12.68,
  elevation_m: null,
  description: "",
  version: 3,
};

describe("site bodies", () => {
  it("leaves blank coordinates out of a new site", () => {
    expect(siteCreateBody({ ...emptySiteForm, name: " Hut 1 ", latitude: "52.1", elevation: "" })).toEqual({
      name: "Hut 1",
      location: "",
      description: "",
      latitude_deg: 52.1,
    });
  });

  it("sends text that is no number as it is, for the server to name the field", () => {
    expect(siteCreateBody({ ...emptySiteForm, name: "A", longitude: "east" }).longitude_deg).toBe("east");
  });

  it("patches only what changed, with the version read; a cleared coordinate is null", () => {
    const values = { ...siteFormOf(site), location: "Niemegk", latitude: "", elevation: "78" };
    expect(sitePatchBody(values, site)).toEqual({
      version: 3,
      location: "Niemegk",
      latitude_deg: null,
      elevation_m: 78,
    });
    expect(isUnchanged(sitePatchBody(siteFormOf(site), site))).toBe(true);
  });
});

describe("survey bodies", () => {
  it("reads the datetime-local value as UTC", () => {
    expect(utcFromInput("2026-03-14T09:26")).toBe("2026-03-14T09:26:00Z");
    expect(utcFromInput("2026-03-14T09:26:53")).toBe("2026-03-14T09:26:53Z");
    expect(utcFromInput("")).toBe("");
    expect(utcInputNow(new Date("2026-03-14T09:26:53.123Z"))).toBe("2026-03-14T09:26");
  });

  it("sends the quantities given", () => {
    expect(
      surveyCreateBody({
        measuredAt: "2026-03-14T09:26",
        magnitude: "49512.3",
        inclination: "",
        declination: "4.1",
        noise: "",
        note: " observatory ",
      }),
    ).toEqual({ measured_at: "2026-03-14T09:26:00Z", magnitude_nt: 49512.3, declination_deg: 4.1, note: "observatory" });
  });
});

describe("survey chart points", () => {
  const surveys = [
    { id: 3, measured_at: "2026-03-02T00:00:00Z", magnitude_nt: 49510, noise_peak_to_peak_nt: 2.1, source: "run", run_id: 7 },
    { id: 2, measured_at: "2026-03-01T00:00:00Z", magnitude_nt: null, noise_peak_to_peak_nt: 3.0, source: "entered" },
    { id: 1, measured_at: "2026-02-01T00:00:00", magnitude_nt: 49500, noise_peak_to_peak_nt: null, source: "entered" },
  ];

  it("takes the surveys that give the quantity, oldest first, marked by source", () => {
    expect(surveyPoints(surveys, "magnitude_nt")).toEqual({
      time_ms: [Date.UTC(2026, 1, 1), Date.UTC(2026, 2, 2)],
      time_utc: ["2026-02-01 00:00:00.000", "2026-03-02 00:00:00.000"],
      value: [49500, 49510],
      source: ["entered", "from run"],
      symbol: ["circle", "diamond"],
      runId: [null, 7],
    });
    expect(surveyPoints(surveys, "noise_peak_to_peak_nt").value).toEqual([3.0, 2.1]);
  });

  it("gives a lone survey a day either side, in UTC", () => {
    expect(singleTimeRange([Date.UTC(2026, 2, 2, 12), Date.UTC(2026, 2, 2, 12)])).toEqual([
      "2026-03-01 12:00:00.000",
      "2026-03-03 12:00:00.000",
    ]);
    expect(singleTimeRange([1, 2])).toBeNull();
  });
});
