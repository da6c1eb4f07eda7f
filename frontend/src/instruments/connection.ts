/**
 * How the station reaches an instrument: a serial port (with its line settings) or a URL
 * ("socket://host:port", "rfc2217://…", "modbus-tcp://host:port", with an optional device id).
 */

import type { Schemas } from "../api/client";

export type SerialConnectionBody = Schemas["SerialConnection"];
export type UrlConnectionBody = Schemas["UrlConnection"];
export type Parity = SerialConnectionBody["parity"];

export type ConnectionBody = SerialConnectionBody | UrlConnectionBody;

export type ConnectionMode = "none" | "serial" | "url";

export interface ConnectionForm {
  mode: ConnectionMode;
  port: string;
  baudrate: string;
  bytesize: string;
  parity: Parity;
  stopbits: string;
  timeout: string;
  url: string;
  deviceId: string;
}

/** The form's starting values: the contract's defaults for a serial line. */
export const newConnectionForm = (): ConnectionForm => ({
  mode: "none",
  port: "",
  baudrate: "9600",
  bytesize: "8",
  parity: "N",
  stopbits: "1",
  timeout: "1",
  url: "",
  deviceId: "",
});

const number = (text: string): number => (text.trim() === "" ? Number.NaN : Number(text));

/** The `connection` of a request: null when none is given. */
export function connectionBody(form: ConnectionForm): ConnectionBody | null {
  switch (form.mode) {
    case "none":
      return null;
    case "serial":
      return {
        port: form.port.trim(),
        baudrate: number(form.baudrate),
        // the selects offer only the allowed values; the server checks them all the same
        bytesize: number(form.bytesize) as SerialConnectionBody["bytesize"],
        parity: form.parity,
        stopbits: number(form.stopbits) as SerialConnectionBody["stopbits"],
        timeout_s: number(form.timeout),
      };
    case "url":
      return {
        url: form.url.trim(),
        ...(form.deviceId.trim() === "" ? {} : { device_id: number(form.deviceId) }),
      };
  }
}

export const PARITY_NAME: Record<Parity, string> = { N: "none", E: "even", O: "odd" };

/** "/dev/ttyUSB0, 9600 baud, 8N1, timeout 1 s" or "modbus-tcp://10.0.0.5:502, device 1". */
export function describeConnection(connection: Partial<SerialConnectionBody & UrlConnectionBody> | null | undefined): string {
  if (!connection) return "Not set";
  if (connection.url) {
    return connection.device_id !== undefined && connection.device_id !== null
      ? `${connection.url}, device ${connection.device_id}`
      : connection.url;
  }
  if (connection.port) {
    const frame = `${connection.bytesize ?? 8}${connection.parity ?? "N"}${connection.stopbits ?? 1}`;
    return `${connection.port}, ${connection.baudrate ?? 9600} baud, ${frame}, timeout ${connection.timeout_s ?? 1} s`;
  }
  return "Not set";
}
