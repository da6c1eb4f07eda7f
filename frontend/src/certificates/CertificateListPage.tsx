/**
 * The certificates portal, for auditors and everyone logged in: every issued certificate,
 * newest first, found by number, status, procedure and issue time (UTC), with its run and
 * its three files. The filters live in the URL.
 */
import { keepPreviousData, useQuery } from "@tanstack/react-query";
import { Link } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { localInputToUtcIso, utcIsoToLocalInput } from "../audit/filters";
import { formatUtc } from "../format/quantity";
import { plainMessage } from "../instruments/formErrors";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError, invalidProps } from "../layout/FormFields";
import { FilterSelect, ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { oneOf } from "../layout/listParams";
import { useListParams } from "../layout/useListParams";
import { type Procedure, PROCEDURES, procedureName } from "../runs/procedures";
import { CertificateDownloads } from "./CertificateDownloads";
import { CertificateStatusBadge, statusText } from "./CertificateStatus";
import { CERTIFICATE_STATUSES, type CertificateFilters, certificateListQuery, type CertificateStatus } from "./queries";
import { verifyHref } from "./verification";

const PAGE = 50;

export function CertificateListPage() {
  const { params, offset, set: setFilter } = useListParams();
  const filters: CertificateFilters = {
    q: params.get("q") ?? "",
    status: oneOf<CertificateStatus>(params.get("status"), CERTIFICATE_STATUSES),
    procedure: oneOf<Procedure>(params.get("procedure"), PROCEDURES),
    issued_from: params.get("issued_from") ?? "",
    issued_to: params.get("issued_to") ?? "",
  };
  const certificates = useQuery({ ...certificateListQuery(filters, PAGE, offset), placeholderData: keepPreviousData });
  const messages = fieldMessages(certificates.error);
  const error = (field: string) => plainMessage(messageFor(messages, field));

  const filtered = Object.values(filters).some(Boolean);

  return (
    <>
      <h1>Certificates</h1>
      <p className="muted">
        Every calibration certificate the laboratory issued, newest first. Anyone can check a certificate on the{" "}
        <Link to="/verify">public verification page</Link>.
      </p>
      <ListToolbar label="Find certificates">
        <SearchBox id="certificate-search" label="Number" placeholder="e.g. GL-2026" value={filters.q ?? ""}
                   onSearch={(q) => setFilter("q", q)} />
        <FilterSelect id="certificate-status" label="Status" value={filters.status ?? ""}
                      options={CERTIFICATE_STATUSES.map((s) => ({ value: s, label: statusText[s] }))}
                      onChange={(v) => setFilter("status", v)} />
        <FilterSelect id="certificate-procedure" label="Procedure" value={filters.procedure ?? ""}
                      options={PROCEDURES.map((p) => ({ value: p, label: procedureName[p] }))}
                      onChange={(v) => setFilter("procedure", v)} />
        <div className="toolbar-field">
          <label htmlFor="certificate-from">Issued from (UTC)</label>
          <input id="certificate-from" type="datetime-local" step={1}
                 value={utcIsoToLocalInput(filters.issued_from) || (filters.issued_from ?? "")}
                 onChange={(e) => setFilter("issued_from", localInputToUtcIso(e.target.value) ?? "")}
                 {...invalidProps("certificate-from", error("issued_from"))} />
          <FieldError id="certificate-from" message={error("issued_from")} />
        </div>
        <div className="toolbar-field">
          <label htmlFor="certificate-to">Issued to (UTC)</label>
          <input id="certificate-to" type="datetime-local" step={1}
                 value={utcIsoToLocalInput(filters.issued_to) || (filters.issued_to ?? "")}
                 onChange={(e) => setFilter("issued_to", localInputToUtcIso(e.target.value) ?? "")}
                 {...invalidProps("certificate-to", error("issued_to"))} />
          <FieldError id="certificate-to" message={error("issued_to")} />
        </div>
      </ListToolbar>
      {certificates.isPending && <Loading what="certificates" />}
      <ErrorMessage error={certificates.error} title="Could not load the certificates" />
      {certificates.data && certificates.data.items.length === 0 && (
        <p>{filtered ? "No certificate matches these filters." : "No certificates issued yet."}</p>
      )}
      {certificates.data && certificates.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Certificates, newest first</caption>
          <thead>
            <tr>
              <th scope="col">Number</th>
              <th scope="col">Status</th>
              <th scope="col">Run</th>
              <th scope="col">Issued (UTC)</th>
              <th scope="col">Issued by</th>
              <th scope="col">Downloads</th>
            </tr>
          </thead>
          <tbody>
            {certificates.data.items.map((c) => (
              <tr key={c.id}>
                <td className="nowrap">
                  <Link to={verifyHref(c.number)} title="Its public verification">{c.number}</Link>
                  {c.replaces_number && <div className="hint">replaces {c.replaces_number}</div>}
                </td>
                <td>
                  <CertificateStatusBadge status={c.status} />
                  {c.replaced_by_number && <div className="hint">by {c.replaced_by_number}</div>}
                </td>
                <td className="nowrap">
                  <Link to={`/runs/${c.run_id}`}>Run {c.run_id}</Link>
                </td>
                <td className="nowrap">{formatUtc(c.issued_at)}</td>
                <td>{c.issued_by_email}</td>
                <td>
                  <CertificateDownloads certificate={c} compact />
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {certificates.data && (
        <ListControls total={certificates.data.total} limit={PAGE} offset={offset}
                      onOffset={(o) => setFilter("offset", o ? String(o) : "")} />
      )}
    </>
  );
}
