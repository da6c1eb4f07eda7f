import { describe, expect, it } from "vitest";

import { accuracyBody, accuracyTerm, describeDistribution, describeTerm, newAccuracyRow } from "./accuracy";
import { connectionBody, describeConnection, newConnectionForm } from "./connection";

describe("accuracy rows → request body", () => {
  it("sends only the fields of each kind, numbers as numbers", () => {
    const rows = [
      { ...newAccuracyRow("ppm_of_reading"), ppm: "15", note: " datasheet " },
      { ...newAccuracyRow("ppm_of_range"), ppm: "4", range: "10", unit: " V" },
      { ...newAccuracyRow("absolute"), value: "0.1", unit: "nT", distribution: "normal" as const, coverageFactor: "2" },
    ];
    expect(accuracyBody(rows)).toEqual([
      { kind: "ppm_of_reading", ppm: 15, distribution: "rectangular", coverage_factor: 2, note: "datasheet" },
      { kind: "ppm_of_range", ppm: 4, range: 10, unit: "V", distribution: "rectangular", coverage_factor: 2, note: "" },
      { kind: "absolute", value: 0.1, unit: "nT", distribution: "normal", coverage_factor: 2, note: "" },
    ]);
    const normal = accuracyTerm({ ...newAccuracyRow("ppm_of_reading"), ppm: "1", distribution: "normal", coverageFactor: "3" });
    expect(normal).toMatchObject({ distribution: "normal", coverage_factor: 3 });
  });

  it("sends no accuracy (null) without rows", () => {
    expect(accuracyBody([])).toBeNull();
  });

  it("leaves a blank number for the server to name (NaN goes out as null)", () => {
    const term = accuracyTerm({ ...newAccuracyRow("ppm_of_reading"), ppm: " " });
    expect(JSON.parse(JSON.stringify(term))).toEqual({ kind: "ppm_of_reading", ppm: null, distribution: "rectangular", coverage_factor: 2, note: "" });
  });

  it("reads terms back for people", () => {
    expect(describeTerm({ kind: "ppm_of_reading", ppm: 15 })).toBe("±15 ppm of reading");
    expect(describeTerm({ kind: "ppm_of_range", ppm: 4, range: 10, unit: "V" })).toBe("±4 ppm of the 10 V range");
    expect(describeTerm({ kind: "absolute", value: 0.1, unit: "nT" })).toBe("±0.1 nT");
    expect(describeDistribution({ kind: "absolute", distribution: "normal", coverage_factor: 2 })).toBe(
      "normal, expanded uncertainty U (k = 2)",
    );
    expect(describeDistribution({ kind: "absolute", distribution: "rectangular" })).toBe("rectangular, half-width");
  });
});

describe("connection form → request body", () => {
  it("gives null, a serial line, or a URL", () => {
    const form = newConnectionForm();
    expect(connectionBody(form)).toBeNull();
    expect(connectionBody({ ...form, mode: "serial", port: " /dev/ttyUSB0 " })).toEqual({
      port: "/dev/ttyUSB0", baudrate: 9600, bytesize: 8, parity: "N", stopbits: 1, timeout_s: 1,
    });
    expect(connectionBody({ ...form, mode: "url", url: "modbus-tcp://10.0.0.5:502" })).toEqual({
      url: "modbus-tcp://10.0.0.5:502",
    });
    expect(connectionBody({ ...form, mode: "url", url: "modbus-tcp://10.0.0.5:502", deviceId: "3" })).toEqual({
      url: "modbus-tcp://10.0.0.5:502", device_id: 3,
    });
  });

  it("describes a connection in one line", () => {
    expect(describeConnection(null)).toBe("Not set");
    expect(describeConnection({ port: "/dev/ttyUSB0", baudrate: 19200, bytesize: 8, parity: "E", stopbits: 1, timeout_s: 2 }))
      .toBe("/dev/ttyUSB0, 19200 baud, 8E1, timeout 2 s");
    expect(describeConnection({ url: "socket://127.0.0.1:5025", device_id: null })).toBe("socket://127.0.0.1:5025");
    expect(describeConnection({ url: "modbus-tcp://10.0.0.5:502", device_id: 1 })).toBe("modbus-tcp://10.0.0.5:502, device 1");
  });
});
