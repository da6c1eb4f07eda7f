import type { FieldMessages } from "../api/errors";

/**
 * The server's messages about the fields under `prefix`, keyed by the field's name below it,
 * with a union's tag left out: for prefix "accuracy.0" and tags ["ppm_of_reading", …],
 * "accuracy.0.ppm_of_reading.ppm" → "ppm"; a message about the item itself is under "".
 */
export function messagesUnder(
  messages: FieldMessages,
  prefix: string,
  tags: readonly string[] = [],
): Record<string, string> {
  const out: Record<string, string[]> = {};
  for (const [key, message] of Object.entries(messages)) {
    if (key !== prefix && !key.startsWith(`${prefix}.`)) continue;
    const rest = key === prefix ? [] : key.slice(prefix.length + 1).split(".");
    if (rest.length > 0 && tags.includes(rest[0]!)) rest.shift();
    (out[rest.join(".")] ??= []).push(message);
  }
  return Object.fromEntries(Object.entries(out).map(([k, v]) => [k, [...new Set(v)].join("; ")]));
}

/** Strip pydantic's "Value error, " from a message shown next to its field. */
export const plainMessage = (message: string | undefined): string | undefined =>
  message?.replace(/^Value error, /, "");
