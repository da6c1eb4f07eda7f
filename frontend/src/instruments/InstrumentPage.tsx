/**
 * One instrument: what it is, how it is reached, its accuracy specification, the edit of its
 * status and interval, the certificates received (with their documents) and the runs that
 * used it (the impact review when it is found out of tolerance).
 */
import { keepPreviousData, useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useEffect, useState } from "react";
import { Link, useParams } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { saveBlob } from "../certificates/download";
import { formatPlain, formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError, invalidProps } from "../layout/FormFields";
import { ListControls } from "../layout/ListControls";
import { SaveError } from "../layout/SaveError";
import { procedureName } from "../runs/procedures";
import { StateBadge } from "../runs/StateBadge";
import { type AccuracyTermRead, describeDistribution, describeTerm } from "./accuracy";
import { CalibrationBadge } from "./CalibrationBadge";
import { describeDays, INSTRUMENT_STATUSES, type InstrumentStatus, instrumentLabel, kindName, statusName } from "./calibration";
import { describeConnection } from "./connection";
import { plainMessage } from "./formErrors";
import { CertificateForm } from "./CertificateForm";
import { InputField } from "./InstrumentFields";
import {
  attachCertificateFileMutation,
  fetchCertificateFile,
  type InstrumentCertificate,
  type InstrumentDetail,
  instrumentKeys,
  instrumentQuery,
  instrumentRunsQuery,
  updateInstrumentMutation,
} from "./queries";

export function InstrumentPage() {
  const id = Number(useParams().instrumentId);
  const instrument = useQuery(instrumentQuery(id));
  const me = useQuery(meQuery());
  const canEdit = canOperate(me.data?.role);

  if (instrument.isPending) return <Loading what="the instrument" />;
  if (instrument.error) return <ErrorMessage error={instrument.error} title="Could not load the instrument" />;
  const { data } = instrument;

  return (
    <>
      <p className="breadcrumb">
        <Link to="/instruments">Instruments</Link>
      </p>
      <h1>{instrumentLabel(data)}</h1>
      <dl className="facts">
        <dt>Kind</dt>
        <dd>{kindName[data.kind]}</dd>
        <dt>Make</dt>
        <dd>{data.make}</dd>
        <dt>Model</dt>
        <dd>{data.model}</dd>
        <dt>Serial number</dt>
        <dd>{data.serial}</dd>
        <dt>Status</dt>
        <dd>{statusName[data.status]}</dd>
        <dt>Calibration interval</dt>
        <dd>{data.calibration_interval_days ? `${data.calibration_interval_days} days` : "Not set"}</dd>
        <dt>Calibration due</dt>
        <dd>
          {data.calibration_due ? (
            <>
              {data.calibration_due}
              {data.days_until_due !== null && data.days_until_due !== undefined && (
                <span className="muted"> ({describeDays(data.days_until_due)})</span>
              )}{" "}
            </>
          ) : (
            "—"
          )}{" "}
          <CalibrationBadge instrument={data} />
        </dd>
        <dt>Connection</dt>
        <dd>{describeConnection(data.connection)}</dd>
      </dl>
      <p>
        <Link to={`/audit?entity=instruments&entity_id=${data.id}`}>History of this instrument (audit trail)</Link>
      </p>

      <AccuracyTable terms={data.accuracy ?? null} />
      {canEdit && <EditInstrument instrument={data} />}
      <CertificatesReceived instrument={data} canEdit={canEdit} />
      {canEdit && <CertificateForm instrument={data} />}
      <InstrumentRuns instrumentId={data.id} />
    </>
  );
}

function AccuracyTable({ terms }: { terms: AccuracyTermRead[] | null }) {
  return (
    <section aria-labelledby="accuracy-heading">
      <h2 id="accuracy-heading">Accuracy specification</h2>
      {!terms || terms.length === 0 ? (
        <p className="muted">No accuracy specification entered.</p>
      ) : (
        <table className="details-table">
          <caption className="visually-hidden">Accuracy terms; the bound of one reading is their sum</caption>
          <thead>
            <tr>
              <th scope="col">Term</th>
              <th scope="col">Bound</th>
              <th scope="col">Read as</th>
              <th scope="col">Note</th>
            </tr>
          </thead>
          <tbody>
            {terms.map((term, i) => (
              <tr key={i}>
                <th scope="row">{i + 1}</th>
                <td>{describeTerm(term)}</td>
                <td>{describeDistribution(term)}</td>
                <td>{term.note || "—"}</td>
              </tr>
            ))}
          </tbody>
          <tfoot>
            <tr>
              <td colSpan={4} className="hint">
                The bound of one reading is the sum of the terms.
              </td>
            </tr>
          </tfoot>
        </table>
      )}
    </section>
  );
}

/** Status and interval; the version read goes with the edit, a stale one is refused (409). */
function EditInstrument({ instrument }: { instrument: InstrumentDetail }) {
  const queryClient = useQueryClient();
  const [status, setStatus] = useState<InstrumentStatus>(instrument.status);
  const intervalText = (days: number | null | undefined) => (days ? String(days) : "");
  const [interval, setIntervalText] = useState(intervalText(instrument.calibration_interval_days));
  const [saved, setSaved] = useState(false);
  const update = useMutation({
    ...updateInstrumentMutation(instrument.id),
    onSuccess: () => {
      setSaved(true);
      void queryClient.invalidateQueries({ queryKey: instrumentKeys.all });
    },
  });
  const { reset } = update;
  // A new version (saved here, or fetched by Reload after a 409): edit from what it is now.
  useEffect(() => {
    setStatus(instrument.status);
    setIntervalText(intervalText(instrument.calibration_interval_days));
    reset();
  }, [instrument.version, instrument.status, instrument.calibration_interval_days, reset]);
  const messages = fieldMessages(update.error);
  const intervalError = plainMessage(messageFor(messages, "calibration_interval_days"));

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setSaved(false);
    const body: { version: number; status?: InstrumentStatus; calibration_interval_days?: number | null } = {
      version: instrument.version,
    };
    if (status !== instrument.status) body.status = status;
    const days = interval.trim() === "" ? null : Number(interval);
    if (days !== (instrument.calibration_interval_days ?? null)) {
      body.calibration_interval_days = days;
    }
    update.mutate(body);
  }

  return (
    <section aria-labelledby="edit-heading" className="card">
      <h2 id="edit-heading">Status and calibration interval</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <label htmlFor="edit-status">Status</label>
        <div>
          <select id="edit-status" className="wide" value={status}
                  onChange={(e) => setStatus(e.target.value as InstrumentStatus)}
                  {...invalidProps("edit-status", messageFor(messages, "status"))}>
            {INSTRUMENT_STATUSES.map((s) => <option key={s} value={s}>{statusName[s]}</option>)}
          </select>
          <p className="hint">Only an active instrument in calibration may be used in a run.</p>
          <FieldError id="edit-status" message={plainMessage(messageFor(messages, "status"))} />
        </div>
        <InputField id="edit-interval" label="Calibration interval (days)" type="number" unit="days"
                    value={interval} onChange={setIntervalText} error={intervalError} />
        <div className="span">
          <SaveError
            error={update.error}
            title="Not saved"
            onReload={() => void queryClient.refetchQueries({ queryKey: instrumentKeys.detail(instrument.id) })}
          />
          {saved && !update.isPending && <p role="status" className="notice">Saved.</p>}
          <button type="submit" disabled={update.isPending}>
            {update.isPending ? "Saving…" : "Save"}
          </button>
        </div>
      </form>
    </section>
  );
}

function CertificatesReceived({ instrument, canEdit }: { instrument: InstrumentDetail; canEdit: boolean }) {
  const certificates = instrument.certificates;
  return (
    <section aria-labelledby="certificates-heading">
      <h2 id="certificates-heading">Certificates received</h2>
      {certificates.length === 0 ? (
        <p className="muted">No calibration certificate entered yet.</p>
      ) : (
        <table>
          <caption className="visually-hidden">Calibration certificates received, newest calibration first</caption>
          <thead>
            <tr>
              <th scope="col">Certificate</th>
              <th scope="col">Issuer</th>
              <th scope="col">Calibrated</th>
              <th scope="col">Due</th>
              <th scope="col">Values (U with k)</th>
              <th scope="col">Document</th>
            </tr>
          </thead>
          <tbody>
            {certificates.map((certificate) => (
              <tr key={certificate.id}>
                <th scope="row">{certificate.certificate_number}</th>
                <td>{certificate.issuer}</td>
                <td className="nowrap">{certificate.calibration_date}</td>
                <td className="nowrap">{certificate.due_date}</td>
                <td>
                  {certificate.values.length === 0 ? (
                    "—"
                  ) : (
                    <ul className="plain">
                      {certificate.values.map((v, i) => (
                        <li key={i}>
                          {v.quantity}: {formatPlain(v.value, 9)} {v.unit}, U = {formatPlain(v.expanded_uncertainty, 9)}{" "}
                          {v.unit} (k = {formatPlain(v.coverage_factor ?? 2, 3)})
                        </li>
                      ))}
                    </ul>
                  )}
                </td>
                <td>
                  <CertificateDocument instrumentId={instrument.id} certificate={certificate} canEdit={canEdit} />
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}

/** Download the stored document, or attach one (once: a stored document is never replaced). */
function CertificateDocument(props: { instrumentId: number; certificate: InstrumentCertificate; canEdit: boolean }) {
  const { certificate, instrumentId } = props;
  const queryClient = useQueryClient();
  const [file, setFile] = useState<File | null>(null);
  const download = useMutation({
    mutationFn: async () => {
      const blob = await fetchCertificateFile(instrumentId, certificate.id);
      saveBlob(blob, certificate.file_name ?? `${certificate.certificate_number}`);
    },
  });
  const attach = useMutation({
    ...attachCertificateFileMutation(instrumentId),
    onSuccess: () => void queryClient.invalidateQueries({ queryKey: instrumentKeys.detail(instrumentId) }),
  });
  const inputId = `certificate-${certificate.id}-file`;

  if (certificate.file_name) {
    return (
      <>
        <button type="button" className="secondary small" disabled={download.isPending}
                onClick={() => download.mutate()}>
          Download {certificate.file_name}
        </button>
        {certificate.file_sha256 && (
          <p className="hint">
            SHA-256 <code className="hash">{certificate.file_sha256}</code>
          </p>
        )}
        <ErrorMessage error={download.error} title="The document could not be downloaded" />
      </>
    );
  }
  if (!props.canEdit) return <span className="muted">No document</span>;
  return (
    <div className="attach">
      <label htmlFor={inputId} className="visually-hidden">
        Document of certificate {certificate.certificate_number} (PDF or XML)
      </label>
      <input id={inputId} type="file" accept=".pdf,.xml,application/pdf,application/xml,text/xml"
             onChange={(e) => setFile(e.target.files?.[0] ?? null)} />
      <button type="button" className="secondary small" disabled={!file || attach.isPending}
              onClick={() => file && attach.mutate({ certificateId: certificate.id, file })}>
        {attach.isPending ? "Attaching…" : "Attach file"}
      </button>
      <ErrorMessage error={attach.error} title="The document was not attached" />
    </div>
  );
}

const RUN_PAGE = 20;

/** The reverse trace: every run that used the instrument, with our certificate from it. */
function InstrumentRuns({ instrumentId }: { instrumentId: number }) {
  const [offset, setOffset] = useState(0);
  const runs = useQuery({ ...instrumentRunsQuery(instrumentId, RUN_PAGE, offset), placeholderData: keepPreviousData });
  return (
    <section aria-labelledby="impact-heading">
      <h2 id="impact-heading">Runs that used this instrument (impact review)</h2>
      <p className="hint">
        Should the instrument be found out of tolerance, these runs and the certificates issued
        from them are the ones to review.
      </p>
      {runs.isPending && <Loading what="the runs" />}
      <ErrorMessage error={runs.error} title="Could not load the runs" />
      {runs.data && runs.data.items.length === 0 && <p className="muted">No run has used this instrument.</p>}
      {runs.data && runs.data.items.length > 0 && (
        <table aria-labelledby="impact-heading">
          <thead>
            <tr>
              <th scope="col">Run</th>
              <th scope="col">State</th>
              <th scope="col">Procedure</th>
              <th scope="col">Created (UTC)</th>
              <th scope="col">Its certificate in force</th>
              <th scope="col">Our certificate</th>
            </tr>
          </thead>
          <tbody>
            {runs.data.items.map((run) => {
              const used = run.instruments.find((i) => i.id === instrumentId);
              const inForce = used?.certificate_in_force;
              return (
                <tr key={run.id}>
                  <td className="nowrap">
                    <Link to={`/runs/${run.id}`}>Run {run.id}</Link>
                  </td>
                  <td>
                    <StateBadge state={run.state} />
                  </td>
                  <td>{procedureName[run.procedure]}</td>
                  <td className="nowrap">{formatUtc(run.created_at)}</td>
                  <td>{inForce ? `${inForce.certificate_number} (${inForce.issuer}, due ${inForce.due_date})` : "—"}</td>
                  <td>{run.certificate ? run.certificate.number : "—"}</td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
      {runs.data && runs.data.total > 0 && (
        <ListControls total={runs.data.total} limit={RUN_PAGE} offset={offset} onOffset={setOffset} />
      )}
    </section>
  );
}
