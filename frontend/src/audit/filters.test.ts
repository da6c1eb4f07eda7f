import { describe, expect, it } from "vitest";

import {
  auditQuery,
  changesOf,
  emptyAuditFilters,
  formatValue,
  localInputToUtcIso,
  queryToForm,
  queryToSearch,
  searchToQuery,
  utcIsoToLocalInput,
} from "./filters";

describe("datetime-local ↔ UTC ISO", () => {
  it("reads the typed time as UTC, whatever the browser's zone", () => {
    expect(localInputToUtcIso("2026-03-14T09:26")).toBe("2026-03-14T09:26:00Z");
    expect(localInputToUtcIso("2026-03-14T09:26:05")).toBe("2026-03-14T09:26:05Z");
    expect(localInputToUtcIso("2026-03-14T09:26:05.250")).toBe("2026-03-14T09:26:05.250Z");
    expect(localInputToUtcIso("  ")).toBeUndefined();
    expect(localInputToUtcIso("yesterday")).toBe("yesterday"); // the server says what is wrong
  });

  it("shows a UTC time back in the input", () => {
    expect(utcIsoToLocalInput("2026-03-14T09:26:00Z")).toBe("2026-03-14T09:26");
    expect(utcIsoToLocalInput("2026-03-14T09:26:05Z")).toBe("2026-03-14T09:26:05");
    expect(utcIsoToLocalInput("2026-03-14T10:26:00+01:00")).toBe("2026-03-14T09:26");
    expect(utcIsoToLocalInput("")).toBe("");
    expect(utcIsoToLocalInput("nonsense")).toBe("");
  });
});

describe("audit query", () => {
  it("leaves blanks out and converts the times", () => {
    expect(auditQuery(emptyAuditFilters)).toEqual({});
    expect(
      auditQuery({ entity: "instruments", entityId: " 7 ", actor: " a@b.example ", action: "update",
                   from: "2026-01-01T00:00", to: "2026-02-01T12:30" }),
    ).toEqual({ entity: "instruments", entity_id: 7, actor: "a@b.example", action: "update",
                from: "2026-01-01T00:00:00Z", to: "2026-02-01T12:30:00Z" });
  });

  it("round-trips through the URL and back into the form", () => {
    const query = { entity: "runs", entity_id: 3, from: "2026-01-01T00:00:00Z" };
    const search = queryToSearch(query);
    expect(search.toString()).toBe("entity=runs&entity_id=3&from=2026-01-01T00%3A00%3A00Z");
    expect(searchToQuery(search)).toEqual(query);
    expect(queryToForm(query)).toEqual({ ...emptyAuditFilters, entity: "runs", entityId: "3", from: "2026-01-01T00:00" });
  });
});

describe("changes", () => {
  it("tells an update's before and after from a create's values", () => {
    expect(changesOf({ status: { before: "active", after: "retired" }, serial: "S1" })).toEqual([
      { field: "status", before: "active", after: "retired", update: true },
      { field: "serial", after: "S1", update: false },
    ]);
  });

  it("formats values plainly", () => {
    expect(formatValue(null)).toBe("—");
    expect(formatValue("active")).toBe("active");
    expect(formatValue("")).toBe('""');
    expect(formatValue(365)).toBe("365");
    expect(formatValue({ port: "/dev/ttyS0" })).toBe('{"port":"/dev/ttyS0"}');
  });
});
