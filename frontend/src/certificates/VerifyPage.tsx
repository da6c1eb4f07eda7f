/**
 * The public verification page (no login): a certificate's number, or the file received
 * (PDF, DCC XML or JSON), checked against the laboratory's records — whether it was issued
 * here, byte for byte, its status (valid; amended, with the certificate that replaces it;
 * revoked, with the reason and date), its files' SHA-256 and whether each signature verifies.
 * /verify?number=GL-… verifies that number at once.
 */
import { useMutation, useQuery } from "@tanstack/react-query";
import { type FormEvent, useEffect, useState } from "react";
import { Link, useSearchParams } from "react-router-dom";

import type { Schemas } from "../api/client";
import { useToken } from "../auth/session";
import { formatUtc } from "../format/quantity";
import { ErrorMessage } from "../layout/ErrorMessage";
import { publicKeyQuery, type Verification, verifyFileMutation, verifyNumberQuery } from "./queries";
import { fileName, verdictOf, verifyHref } from "./verification";

type Shown = "number" | "file" | null;

export function VerifyPage() {
  const token = useToken();
  const [params, setParams] = useSearchParams();
  const number = (params.get("number") ?? "").trim();
  const [text, setText] = useState(number);
  const [file, setFile] = useState<File | null>(null);
  const [shown, setShown] = useState<Shown>(number ? "number" : null);
  const byNumber = useQuery(verifyNumberQuery(number));
  const byFile = useMutation(verifyFileMutation());

  // a link (or back/forward) changed the number: show it, and its verification
  useEffect(() => {
    setText(number);
    if (number) setShown("number");
  }, [number]);

  function verifyNumber(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    const wanted = text.trim();
    if (!wanted) return;
    setShown("number");
    if (wanted === number) void byNumber.refetch();
    else setParams({ number: wanted });
  }

  function verifyFile(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    if (!file) return;
    setShown("file");
    byFile.mutate(file);
  }

  const pending = shown === "number" ? byNumber.isFetching : shown === "file" ? byFile.isPending : false;
  const error = shown === "number" ? byNumber.error : shown === "file" ? byFile.error : null;
  const answer = shown === "number" ? byNumber.data : shown === "file" ? byFile.data : undefined;

  return (
    <>
      <header className="topbar">
        <span className="brand">Gausslab</span>
        <nav aria-label="Public">
          <Link to="/verify">Verify a certificate</Link>
          {token ? <Link to="/">Back to the laboratory</Link> : <Link to="/login">Log in</Link>}
        </nav>
      </header>
      <main>
        <h1>Verify a certificate</h1>
        <p className="muted">
          Check a calibration certificate against this laboratory's records: enter the number printed on it, or
          upload the file you received. A file is recognised only if it is, byte for byte, one the laboratory
          issued. No login is needed.
        </p>
        <div className="verify-forms">
          <form onSubmit={verifyNumber} className="card form" aria-labelledby="verify-number-heading">
            <h2 id="verify-number-heading">By number</h2>
            <label htmlFor="verify-number">Certificate number</label>
            <div>
              <input id="verify-number" type="text" value={text} placeholder="GL-2026-000001" className="wide"
                     autoComplete="off" spellCheck={false} onChange={(e) => setText(e.target.value)} />
            </div>
            <button type="submit" disabled={!text.trim()}>Verify number</button>
          </form>
          <form onSubmit={verifyFile} className="card form" aria-labelledby="verify-file-heading">
            <h2 id="verify-file-heading">By file</h2>
            <label htmlFor="verify-file">Certificate file (PDF, DCC XML or JSON)</label>
            <div>
              <input id="verify-file" type="file" accept=".pdf,.xml,.json,application/pdf,application/xml,application/json"
                     onChange={(e) => setFile(e.target.files?.[0] ?? null)} />
            </div>
            <button type="submit" disabled={!file || byFile.isPending}>Verify file</button>
          </form>
        </div>
        {pending && <p className="muted">Verifying…</p>}
        <ErrorMessage error={error} title="Could not verify" />
        {answer && !pending && <VerificationBox v={answer} />}
        <PublicKey />
      </main>
    </>
  );
}

function signatureText(file: Schemas["VerifiedFile"]): string {
  if (!file.signature) return "not signed";
  return file.signature_valid ? "verifies" : "does NOT verify";
}

/** The answer, in a box coloured by the status; role="status" so that it is announced. */
export function VerificationBox({ v }: { v: Verification }) {
  const verdict = verdictOf(v);
  const files = v.files ?? [];
  return (
    <div role="status" className={`card verdict verdict-${verdict.tone}`}>
      <p className="verdict-headline">{verdict.headline}</p>
      <p>{v.message}</p>
      {v.found && (
        <dl className="facts">
          <dt>Number</dt>
          <dd>{v.number}</dd>
          <dt>Status</dt>
          <dd>{v.status}</dd>
          <dt>Issued</dt>
          <dd>{formatUtc(v.issued_at)}</dd>
          {v.item && (
            <>
              <dt>Item</dt>
              <dd>{v.item}</dd>
            </>
          )}
          {v.result && (
            <>
              <dt>Result (as printed)</dt>
              <dd>{v.result}</dd>
            </>
          )}
          {v.replaces_number && (
            <>
              <dt>Replaces</dt>
              <dd>
                <Link to={verifyHref(v.replaces_number)}>{v.replaces_number}</Link>
              </dd>
            </>
          )}
          {v.replaced_by_number && (
            <>
              <dt>Replaced by</dt>
              <dd>
                <Link to={verifyHref(v.replaced_by_number)}>{v.replaced_by_number}</Link> (the certificate in force)
              </dd>
            </>
          )}
          {v.status === "revoked" && (
            <>
              <dt>Revoked</dt>
              <dd>{formatUtc(v.revoked_at)}</dd>
              <dt>Reason</dt>
              <dd>{v.revocation_reason ?? "—"}</dd>
            </>
          )}
          {v.uploaded_file && (
            <>
              <dt>The file uploaded is</dt>
              <dd>the {fileName(v.uploaded_file)} of this certificate, unchanged</dd>
            </>
          )}
          {v.signing_key_id && (
            <>
              <dt>Signing key</dt>
              <dd>
                <code>{v.signing_key_id}</code>
              </dd>
            </>
          )}
        </dl>
      )}
      {v.uploaded_sha256 && (
        <p>
          SHA-256 of the uploaded file: <code className="hash">{v.uploaded_sha256}</code>
        </p>
      )}
      {files.length > 0 && (
        <table>
          <caption className="caption">The certificate's files as issued</caption>
          <thead>
            <tr>
              <th scope="col">File</th>
              <th scope="col">SHA-256</th>
              <th scope="col">Ed25519 signature</th>
            </tr>
          </thead>
          <tbody>
            {files.map((f) => (
              <tr key={f.file}>
                <td>
                  {fileName(f.file)}
                  {v.uploaded_file === f.file && <strong> (the file uploaded)</strong>}
                </td>
                <td>
                  <code className="hash">{f.sha256}</code>
                </td>
                <td className={f.signature && !f.signature_valid ? "danger-text" : undefined}>{signatureText(f)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </div>
  );
}

/** The laboratory's public key, for checking the signatures oneself. */
function PublicKey() {
  const [open, setOpen] = useState(false);
  const key = useQuery({ ...publicKeyQuery(), enabled: open });
  return (
    <section aria-labelledby="public-key-heading" className="card">
      <h2 id="public-key-heading">The laboratory's signing key</h2>
      <p className="muted">
        Each file of a certificate is signed with Ed25519 over its exact bytes. The public key lets anyone check the
        signatures independently.
      </p>
      <button type="button" className="secondary" aria-expanded={open} onClick={() => setOpen((o) => !o)}>
        {open ? "Hide the public key" : "Show the public key"}
      </button>
      {open && key.data && (
        <>
          <p>
            {key.data.algorithm}, key id <code>{key.data.key_id}</code>
          </p>
          <pre className="pem">{key.data.pem}</pre>
        </>
      )}
      {open && key.error && <p className="muted">The key could not be loaded.</p>}
    </section>
  );
}
