import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FilterSelect, ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { oneOf } from "../layout/listParams";
import { useListParams } from "../layout/useListParams";
import { CalibrationBadge } from "./CalibrationBadge";
import {
  CALIBRATION_STATES,
  calibrationStateName,
  type CalibrationState,
  INSTRUMENT_KINDS,
  INSTRUMENT_STATUSES,
  type InstrumentKind,
  instrumentLabel,
  type InstrumentStatus,
  kindName,
  statusName,
} from "./calibration";
import { type InstrumentFilters, instrumentListQuery } from "./queries";

const PAGE = 50;

/** The instrument register: search, filters and the calibration state of each, kept in the URL. */
export function InstrumentListPage() {
  const { params, offset, set: setFilter } = useListParams();
  const me = useQuery(meQuery());
  const filters: InstrumentFilters = {
    q: params.get("q") ?? "",
    kind: oneOf<InstrumentKind>(params.get("kind"), INSTRUMENT_KINDS),
    status: oneOf<InstrumentStatus>(params.get("status"), INSTRUMENT_STATUSES),
    calibration_state: oneOf<CalibrationState>(params.get("calibration_state"), CALIBRATION_STATES),
  };
  const instruments = useQuery({ ...instrumentListQuery(filters, PAGE, offset), placeholderData: keepPreviousData });

  const filtered = Object.values(filters).some(Boolean);

  return (
    <>
      <h1>Instruments</h1>
      {canOperate(me.data?.role) && (
        <p>
          <Link to="/instruments/new">Add an instrument</Link>
        </p>
      )}
      <ListToolbar label="Find instruments">
        <SearchBox
          id="instrument-search"
          label="Search"
          placeholder="make, model or serial"
          value={filters.q ?? ""}
          onSearch={(q) => setFilter("q", q)}
        />
        <FilterSelect
          id="instrument-kind"
          label="Kind"
          value={filters.kind ?? ""}
          options={INSTRUMENT_KINDS.map((k) => ({ value: k, label: kindName[k] }))}
          onChange={(v) => setFilter("kind", v)}
        />
        <FilterSelect
          id="instrument-status"
          label="Status"
          value={filters.status ?? ""}
          options={INSTRUMENT_STATUSES.map((s) => ({ value: s, label: statusName[s] }))}
          onChange={(v) => setFilter("status", v)}
        />
        <FilterSelect
          id="instrument-calibration"
          label="Calibration"
          value={filters.calibration_state ?? ""}
          options={CALIBRATION_STATES.map((s) => ({ value: s, label: calibrationStateName[s] }))}
          onChange={(v) => setFilter("calibration_state", v)}
        />
      </ListToolbar>
      {instruments.isPending && <Loading what="instruments" />}
      <ErrorMessage error={instruments.error} title="Could not load the instruments" />
      {instruments.data && instruments.data.items.length === 0 && (
        <p>{filtered ? "No instrument matches these filters." : "No instruments yet."}</p>
      )}
      {instruments.data && instruments.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Instruments</caption>
          <thead>
            <tr>
              <th scope="col">Instrument (make, model, serial)</th>
              <th scope="col">Kind</th>
              <th scope="col">Status</th>
              <th scope="col">Calibration due</th>
            </tr>
          </thead>
          <tbody>
            {instruments.data.items.map((instrument) => (
              <tr key={instrument.id}>
                <td>
                  <Link to={`/instruments/${instrument.id}`}>{instrumentLabel(instrument)}</Link>
                </td>
                <td>{kindName[instrument.kind]}</td>
                <td>{statusName[instrument.status]}</td>
                <td className="nowrap">
                  {instrument.calibration_due ?? "—"} <CalibrationBadge instrument={instrument} />
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {instruments.data && (
        <ListControls
          total={instruments.data.total}
          limit={PAGE}
          offset={offset}
          onOffset={(o) => setFilter("offset", o ? String(o) : "")}
        />
      )}
    </>
  );
}
