/**
 * The certificate of an approved run: a signer issues it (with the customer and item when
 * given); once issued, its number, status, who issued it and when, the three files' SHA-256
 * and the signing key, the downloads, the public verification page, and — for signers, while
 * it is valid — amending (a new certificate that replaces it) and revoking.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link } from "react-router-dom";

import type { Schemas } from "../api/client";
import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { formatUtc } from "../format/quantity";
import { plainMessage } from "../instruments/formErrors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { TextField } from "../layout/TextField";
import { certificateActions, issueHint } from "../reviews/visibility";
import { runKeys } from "../runs/queries";
import { CertificateDownloads } from "./CertificateDownloads";
import { CertificateStatusBadge } from "./CertificateStatus";
import { amendmentRequest, certificateRequest, type CustomerForm, emptyCustomerForm } from "./certificateForm";
import {
  amendCertificateMutation,
  type Certificate,
  certificateKeys,
  issueCertificateMutation,
  revokeCertificateMutation,
} from "./queries";
import { verifyHref } from "./verification";

type Run = Schemas["RunRead"];

export function CertificatePanel({ run }: { run: Run }) {
  const queryClient = useQueryClient();
  const me = useQuery(meQuery());
  const certificate = run.certificate ?? null;
  const actions = certificateActions(me.data?.role, run.state, certificate);
  const hint = certificate ? null : issueHint(me.data?.role, run.state);

  /** The certificate in force changed (issued, amended, revoked): show it, then re-read. */
  function show(updated: Certificate) {
    queryClient.setQueryData(runKeys.detail(run.id), { ...run, certificate: updated });
    void queryClient.invalidateQueries({ queryKey: runKeys.detail(run.id), exact: true });
    void queryClient.invalidateQueries({ queryKey: certificateKeys.all });
  }

  return (
    <section aria-labelledby="certificate-heading" className="card">
      <h2 id="certificate-heading">Certificate</h2>
      {hint && <p className="muted">{hint}</p>}
      {!certificate && actions.issue && <IssueForm runId={run.id} onIssued={show} />}
      {certificate && (
        <>
          <CertificateFacts certificate={certificate} />
          <CertificateDownloads certificate={certificate} />
          <p>
            <Link to={verifyHref(certificate.number)}>Public verification page of {certificate.number}</Link>
          </p>
          {(actions.amend || actions.revoke) && (
            <SignerActions certificate={certificate} amend={actions.amend} revoke={actions.revoke} onChanged={show} />
          )}
        </>
      )}
    </section>
  );
}

function CertificateFacts({ certificate: c }: { certificate: Certificate }) {
  return (
    <dl className="facts">
      <dt>Number</dt>
      <dd>{c.number}</dd>
      <dt>Status</dt>
      <dd>
        <CertificateStatusBadge status={c.status} />
        {c.status === "amended" && c.replaced_by_number && <> — replaced by {c.replaced_by_number}</>}
      </dd>
      <dt>Issued</dt>
      <dd>
        {formatUtc(c.issued_at)} by {c.issued_by_email}
      </dd>
      {c.replaces_number && (
        <>
          <dt>Replaces</dt>
          <dd>
            {c.replaces_number}
            {c.amendment_reason && <>: {c.amendment_reason}</>}
          </dd>
        </>
      )}
      {c.status === "revoked" && (
        <>
          <dt>Revoked</dt>
          <dd>
            {formatUtc(c.revoked_at)}
            {c.revocation_reason && <>: {c.revocation_reason}</>}
          </dd>
        </>
      )}
      <dt>SHA-256 of the PDF</dt>
      <dd>
        <code className="hash">{c.sha256}</code>
      </dd>
      <dt>SHA-256 of the DCC XML</dt>
      <dd>{c.dcc_sha256 ? <code className="hash">{c.dcc_sha256}</code> : <span className="muted">none</span>}</dd>
      <dt>SHA-256 of the JSON</dt>
      <dd>{c.json_sha256 ? <code className="hash">{c.json_sha256}</code> : <span className="muted">none</span>}</dd>
      <dt>Signing key</dt>
      <dd>{c.signing_key_id ? <code>{c.signing_key_id}</code> : <span className="muted">not signed</span>}</dd>
    </dl>
  );
}

/** The customer and item fields shared by the issue and amend forms. */
function CustomerFields(props: {
  idPrefix: string;
  values: CustomerForm;
  set: (patch: Partial<CustomerForm>) => void;
  messages: ReturnType<typeof fieldMessages>;
}) {
  const { idPrefix, values, set, messages } = props;
  const error = (field: string) => plainMessage(messageFor(messages, field));
  return (
    <>
      <TextField id={`${idPrefix}-customer`} label="Customer name" value={values.name}
                 onChange={(name) => set({ name })} error={error("customer.name")}
                 hint="Blank: the laboratory itself (an in-house calibration)." />
      <TextField id={`${idPrefix}-address`} label="Customer address" value={values.address} multiline
                 onChange={(address) => set({ address })} error={error("customer.address")}
                 hint="One line per line, at most 6." />
      <TextField id={`${idPrefix}-item`} label="Item identification" value={values.itemIdentification}
                 onChange={(itemIdentification) => set({ itemIdentification })} error={error("item_identification")}
                 hint="Blank: the coil system as the laboratory's records name it." />
      <TextField id={`${idPrefix}-manufacturer`} label="Item manufacturer" value={values.itemManufacturer}
                 onChange={(itemManufacturer) => set({ itemManufacturer })} error={error("item_manufacturer")} />
    </>
  );
}

function IssueForm({ runId, onIssued }: { runId: number; onIssued: (c: Certificate) => void }) {
  const [values, setValues] = useState<CustomerForm>(emptyCustomerForm);
  const issue = useMutation({ ...issueCertificateMutation(), onSuccess: onIssued });
  const messages = fieldMessages(issue.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    issue.mutate({ runId, body: certificateRequest(values) });
  }

  return (
    <form onSubmit={submit} noValidate className="form grid" aria-label="Issue the certificate">
      <p className="span muted">
        Issuing makes the calibration certificate of this result as PDF, DCC XML and JSON, each
        hashed and signed. An issued certificate is never changed: a correction is an amendment.
      </p>
      <CustomerFields idPrefix="issue" values={values} set={(patch) => setValues((old) => ({ ...old, ...patch }))}
                      messages={messages} />
      <div className="span">
        <ErrorMessage error={issue.error} title="The certificate was not issued" />
        <button type="submit" disabled={issue.isPending}>
          {issue.isPending ? "Issuing…" : "Issue certificate"}
        </button>
      </div>
    </form>
  );
}

type Open = "amend" | "revoke" | null;

function SignerActions(props: {
  certificate: Certificate;
  amend: boolean;
  revoke: boolean;
  onChanged: (c: Certificate) => void;
}) {
  const [open, setOpen] = useState<Open>(null);
  const toggle = (which: Open) => setOpen((old) => (old === which ? null : which));
  const done = (c: Certificate) => {
    setOpen(null);
    props.onChanged(c);
  };
  return (
    <>
      <div className="actions">
        {props.amend && (
          <button type="button" className="secondary" aria-expanded={open === "amend"} onClick={() => toggle("amend")}>
            Amend certificate…
          </button>
        )}
        {props.revoke && (
          <button type="button" className="secondary" aria-expanded={open === "revoke"} onClick={() => toggle("revoke")}>
            Revoke certificate…
          </button>
        )}
      </div>
      {open === "amend" && <AmendForm certificate={props.certificate} onAmended={done} />}
      {open === "revoke" && <RevokeForm certificate={props.certificate} onRevoked={done} />}
    </>
  );
}

function AmendForm({ certificate, onAmended }: { certificate: Certificate; onAmended: (c: Certificate) => void }) {
  const [reason, setReason] = useState("");
  const [values, setValues] = useState<CustomerForm>(emptyCustomerForm);
  const amend = useMutation({ ...amendCertificateMutation(), onSuccess: onAmended });
  const messages = fieldMessages(amend.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    amend.mutate({ id: certificate.id, body: amendmentRequest(reason, values) });
  }

  return (
    <form onSubmit={submit} noValidate className="form grid subform" aria-label={`Amend certificate ${certificate.number}`}>
      <h3 className="span">Amend certificate {certificate.number}</h3>
      <p className="span muted">
        The amendment is a new certificate that names this one and the reason; this one stays on
        file and verifies as “amended”. What you leave blank below (customer, item) is carried over
        from {certificate.number} as it stands.
      </p>
      <TextField id="amend-reason" label="Reason for the amendment" value={reason} multiline required
                 onChange={setReason} error={plainMessage(messageFor(messages, "reason"))} />
      <CustomerFields idPrefix="amend" values={values} set={(patch) => setValues((old) => ({ ...old, ...patch }))}
                      messages={messages} />
      <div className="span">
        <ErrorMessage error={amend.error} title="The certificate was not amended" />
        <button type="submit" disabled={amend.isPending}>
          {amend.isPending ? "Issuing…" : "Issue the amended certificate"}
        </button>
      </div>
    </form>
  );
}

function RevokeForm({ certificate, onRevoked }: { certificate: Certificate; onRevoked: (c: Certificate) => void }) {
  const [reason, setReason] = useState("");
  const revoke = useMutation({ ...revokeCertificateMutation(), onSuccess: onRevoked });
  const messages = fieldMessages(revoke.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    revoke.mutate({ id: certificate.id, reason: reason.trim() });
  }

  return (
    <form onSubmit={submit} noValidate className="form grid subform" aria-label={`Revoke certificate ${certificate.number}`}>
      <h3 className="span">Revoke certificate {certificate.number}</h3>
      <p className="span muted">
        A revoked certificate is withdrawn: the public verification page says so, with the reason.
      </p>
      <TextField id="revoke-reason" label="Reason for revoking" value={reason} multiline required
                 onChange={setReason} error={plainMessage(messageFor(messages, "reason"))} />
      <div className="span">
        <ErrorMessage error={revoke.error} title="The certificate was not revoked" />
        <button type="submit" disabled={revoke.isPending}>
          {revoke.isPending ? "Revoking…" : "Revoke the certificate"}
        </button>
      </div>
    </form>
  );
}
