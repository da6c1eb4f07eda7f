import { keepPreviousData, useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useRef, useState } from "react";

import type { Schemas } from "../api/client";
import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canWrite } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError } from "../layout/FormFields";
import { ListControls } from "../layout/ListControls";
import { TextField } from "../layout/TextField";
import {
  type ApiToken,
  authorizationHeader,
  DEFAULT_TOKEN_LIFETIME_DAYS,
  isRole,
  mintableRoles,
  type Role,
  roleName,
  TOKEN_LIFETIMES_DAYS,
  tokenCreateBody,
  type TokenFormValues,
  tokenState,
  tokenStateName,
} from "./accounts";
import { createTokenMutation, revokeTokenMutation, tokenKeys, tokenListQuery } from "./queries";

const PAGE = 50;

/** The caller's API tokens for automation: create one (its secret shown once), list, revoke. */
export function TokensPage() {
  const me = useQuery(meQuery());
  // the secret lives here only, never in the query cache: leaving the page forgets it
  const [created, setCreated] = useState<Schemas["ApiTokenCreated"] | null>(null);

  if (me.isPending) return <Loading what="your account" />;
  const role = me.data?.role;

  return (
    <>
      <h1>My API tokens</h1>
      <p>
        An API token lets a script or another program use the Gausslab API as you, with the token's role (at most
        your own). It is sent as <code>Authorization: Bearer &lt;secret&gt;</code>.
      </p>
      {created && <NewSecret token={created} onDone={() => setCreated(null)} />}
      {canWrite(role) && isRole(role) ? (
        <NewTokenForm role={role} onCreated={setCreated} />
      ) : (
        <p className="notice">Your role ({role ?? "unknown"}) is read-only: it cannot create API tokens.</p>
      )}
      <TokenList canRevoke={canWrite(role)} />
    </>
  );
}

function NewTokenForm({ role, onCreated }: { role: Role; onCreated: (token: Schemas["ApiTokenCreated"]) => void }) {
  const queryClient = useQueryClient();
  const roles = mintableRoles(role);
  const empty = (): TokenFormValues => ({ name: "", role, expiresInDays: DEFAULT_TOKEN_LIFETIME_DAYS });
  const [values, setValues] = useState<TokenFormValues>(empty);
  const set = (patch: Partial<TokenFormValues>) => setValues((old) => ({ ...old, ...patch }));
  const create = useMutation({
    ...createTokenMutation(),
    onSuccess: (token) => {
      onCreated(token);
      setValues(empty());
      void queryClient.invalidateQueries({ queryKey: tokenKeys.all });
    },
  });
  const messages = fieldMessages(create.error);
  const roleError = messageFor(messages, "role");

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(tokenCreateBody(values));
  }

  return (
    <section aria-labelledby="new-token-heading" className="card">
      <h2 id="new-token-heading">New API token</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <TextField
          id="token-name"
          label="Name"
          value={values.name}
          onChange={(name) => set({ name })}
          hint="What it is for, e.g. nightly export."
          error={messageFor(messages, "name")}
          required
        />
        <label htmlFor="token-role">Role</label>
        <div>
          <select
            id="token-role"
            value={values.role}
            onChange={(e) => set({ role: e.target.value as Role })}
            aria-describedby="token-role-hint"
          >
            {roles.map((r) => (
              <option key={r} value={r}>
                {roleName[r]}
              </option>
            ))}
          </select>
          <p id="token-role-hint" className="hint">
            At most your own role ({roleName[role]}); auditor is read-only.
          </p>
          <FieldError id="token-role" message={roleError} />
        </div>
        <label htmlFor="token-expiry">Expires in</label>
        <div>
          <select
            id="token-expiry"
            value={values.expiresInDays}
            onChange={(e) => set({ expiresInDays: Number(e.target.value) })}
          >
            {TOKEN_LIFETIMES_DAYS.map((days) => (
              <option key={days} value={days}>
                {days} days
              </option>
            ))}
          </select>
          <FieldError id="token-expiry" message={messageFor(messages, "expires_in_days")} />
        </div>
        <div className="span">
          <ErrorMessage error={create.error} title="The token was not created" />
          <button type="submit" disabled={create.isPending}>
            {create.isPending ? "Creating…" : "Create token"}
          </button>
        </div>
      </form>
    </section>
  );
}

/** The secret of the token just created: shown this once, with a copy button. */
function NewSecret({ token, onDone }: { token: Schemas["ApiTokenCreated"]; onDone: () => void }) {
  const input = useRef<HTMLInputElement>(null);
  const [copied, setCopied] = useState<"" | "copied" | "failed">("");

  async function copy() {
    try {
      await navigator.clipboard.writeText(token.secret);
      setCopied("copied");
    } catch {
      // no clipboard permission: select the text so that Ctrl+C copies it
      input.current?.select();
      setCopied(document.execCommand?.("copy") ? "copied" : "failed");
    }
  }

  return (
    <section aria-labelledby="secret-heading" className="card secret-box">
      <h2 id="secret-heading">The secret of “{token.name}”</h2>
      <p className="warning">
        <strong>Copy it now: it will not be shown again.</strong> Gausslab keeps only a hash of it; if it is lost,
        revoke the token and create another.
      </p>
      <label htmlFor="token-secret">Secret</label>
      <div className="actions">
        <input
          id="token-secret"
          ref={input}
          className="secret"
          readOnly
          value={token.secret}
          onFocus={(e) => e.target.select()}
          aria-describedby="token-secret-use"
        />
        <button type="button" onClick={() => void copy()}>
          Copy
        </button>
        <span role="status">
          {copied === "copied" && "Copied to the clipboard."}
          {copied === "failed" && "Could not copy: select the secret and copy it yourself."}
        </span>
      </div>
      <p id="token-secret-use" className="hint">
        Send it as <code>{authorizationHeader("<secret>")}</code>; role {roleName[token.role]}, expires{" "}
        {formatUtc(token.expires_at)}.
      </p>
      <button type="button" className="secondary" onClick={onDone}>
        I have stored it: hide the secret
      </button>
    </section>
  );
}

function TokenList({ canRevoke }: { canRevoke: boolean }) {
  const [offset, setOffset] = useState(0);
  const tokens = useQuery({ ...tokenListQuery(PAGE, offset), placeholderData: keepPreviousData });
  const now = Date.now();

  return (
    <section aria-labelledby="token-list-heading" className="card">
      <h2 id="token-list-heading">Your tokens</h2>
      {tokens.isPending && <Loading what="your tokens" />}
      <ErrorMessage error={tokens.error} title="Could not load your tokens" />
      {tokens.data && tokens.data.items.length === 0 && <p className="muted">No API tokens yet.</p>}
      {tokens.data && tokens.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">API tokens, newest first</caption>
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Role</th>
              <th scope="col">Created (UTC)</th>
              <th scope="col">Expires (UTC)</th>
              <th scope="col">Last used (UTC)</th>
              <th scope="col">State</th>
              {canRevoke && <th scope="col">Revoke</th>}
            </tr>
          </thead>
          <tbody>
            {tokens.data.items.map((token) => (
              <TokenRow key={token.id} token={token} now={now} canRevoke={canRevoke} />
            ))}
          </tbody>
        </table>
      )}
      {tokens.data && (
        <ListControls total={tokens.data.total} limit={PAGE} offset={offset} onOffset={setOffset} />
      )}
    </section>
  );
}

function TokenRow({ token, now, canRevoke }: { token: ApiToken; now: number; canRevoke: boolean }) {
  const queryClient = useQueryClient();
  const [confirming, setConfirming] = useState(false);
  const revoke = useMutation({
    ...revokeTokenMutation(),
    onSuccess: () => {
      setConfirming(false);
      void queryClient.invalidateQueries({ queryKey: tokenKeys.all });
    },
  });
  const state = tokenState(token, now);

  return (
    <tr>
      <td>{token.name}</td>
      <td>{roleName[token.role]}</td>
      <td className="nowrap">{formatUtc(token.created_at)}</td>
      <td className="nowrap">{formatUtc(token.expires_at)}</td>
      <td className="nowrap">{token.last_used_at ? formatUtc(token.last_used_at) : "never"}</td>
      <td>
        <span className={`badge token-${state}`}>{tokenStateName[state]}</span>
        {token.revoked_at && <span className="muted nowrap"> {formatUtc(token.revoked_at)}</span>}
      </td>
      {canRevoke && (
        <td>
          {state === "active" && !confirming && (
            <button
              type="button"
              className="secondary small"
              aria-label={`Revoke ${token.name}`}
              onClick={() => setConfirming(true)}
            >
              Revoke…
            </button>
          )}
          {state === "active" && confirming && (
            <div role="group" aria-label={`Confirm revoking ${token.name}`} className="actions">
              <span>Revoke it? Programs using it are refused at once.</span>
              <button
                type="button"
                className="small"
                disabled={revoke.isPending}
                onClick={() => revoke.mutate(token.id)}
              >
                {revoke.isPending ? "Revoking…" : "Yes, revoke"}
              </button>
              <button type="button" className="secondary small" onClick={() => setConfirming(false)}>
                Cancel
              </button>
            </div>
          )}
          <ErrorMessage error={revoke.error} title="The token was not revoked" />
        </td>
      )}
    </tr>
  );
}
