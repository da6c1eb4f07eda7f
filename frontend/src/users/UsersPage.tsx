import { keepPreviousData, useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";

import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canManageUsers, canReadUsers } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError, invalidProps } from "../layout/FormFields";
import { FilterSelect, ListControls, ListToolbar, SearchBox } from "../layout/ListControls";
import { SaveError } from "../layout/SaveError";
import { TextField } from "../layout/TextField";
import { useListParams } from "../layout/useListParams";
import {
  editWarning,
  emptyUserForm,
  isRole,
  isUnchangedEdit,
  MIN_PASSWORD_LENGTH,
  type Role,
  roleName,
  ROLES,
  savedMessage,
  type User,
  userCreateBody,
  userEditOf,
  type UserEditValues,
  type UserFormValues,
  userPatchBody,
} from "./accounts";
import { createUserMutation, type UserFilters, userKeys, userListQuery, updateUserMutation } from "./queries";

const PAGE = 50;

const ACTIVE_OPTIONS = [
  { value: "true", label: "Active" },
  { value: "false", label: "Deactivated" },
] as const;

/** The accounts: search, filters and paging in the URL; an admin creates users and edits role and state. */
export function UsersPage() {
  const { params, offset, set: setFilter } = useListParams();
  const me = useQuery(meQuery());
  const role = me.data?.role;
  const admin = canManageUsers(role);
  const active = params.get("active");
  const filters: UserFilters = {
    q: params.get("q") ?? "",
    role: isRole(params.get("role")) ? (params.get("role") as Role) : "",
    active: active === "true" || active === "false" ? active : "",
  };
  const readable = canReadUsers(role);
  const users = useQuery({ ...userListQuery(filters, PAGE, offset), placeholderData: keepPreviousData, enabled: readable });
  const [notice, setNotice] = useState<string | null>(null);

  if (me.isPending) return <Loading what="your account" />;
  if (!readable) {
    return (
      <>
        <h1>Users</h1>
        <p role="alert" className="alert">
          Only admins manage users (auditors may read the list). You are logged in as {role ?? "unknown"}.
        </p>
      </>
    );
  }
  const filtered = Object.values(filters).some(Boolean);

  return (
    <>
      <h1>Users</h1>
      {admin ? (
        <NewUserForm onCreated={setNotice} />
      ) : (
        <p className="muted">Read-only: only an admin creates users or changes their role.</p>
      )}
      <ListToolbar label="Find users">
        <SearchBox
          id="user-search"
          label="Search"
          placeholder="part of the email"
          value={filters.q}
          onSearch={(q) => setFilter("q", q)}
        />
        <FilterSelect
          id="user-role-filter"
          label="Role"
          value={filters.role}
          options={ROLES.map((r) => ({ value: r, label: roleName[r] }))}
          onChange={(v) => setFilter("role", v)}
        />
        <FilterSelect
          id="user-active-filter"
          label="State"
          value={filters.active}
          options={ACTIVE_OPTIONS}
          onChange={(v) => setFilter("active", v)}
        />
      </ListToolbar>
      {notice && (
        <p role="status" className="notice">
          {notice}
        </p>
      )}
      {users.isPending && <Loading what="users" />}
      <ErrorMessage error={users.error} title="Could not load the users" />
      {users.data && users.data.items.length === 0 && (
        <p>{filtered ? "No user matches these filters." : "No users yet."}</p>
      )}
      {users.data && users.data.items.length > 0 && (
        <table>
          <caption className="visually-hidden">Users by email</caption>
          <thead>
            <tr>
              <th scope="col">Email</th>
              <th scope="col">Role</th>
              <th scope="col">Active</th>
              <th scope="col">Created (UTC)</th>
              {admin && <th scope="col">Change</th>}
            </tr>
          </thead>
          <tbody>
            {users.data.items.map((user) =>
              admin ? (
                // keyed by version: a save or a reload starts the row from the user as it is now
                <UserEditRow
                  key={`${user.id}-${user.version}`}
                  user={user}
                  isMe={user.id === me.data?.id}
                  onSaved={(text) => setNotice(`${user.email}: ${text}`)}
                />
              ) : (
                <tr key={user.id}>
                  <td>{user.email}</td>
                  <td>{roleName[user.role]}</td>
                  <td>{user.is_active ? "Active" : "Deactivated"}</td>
                  <td className="nowrap">{formatUtc(user.created_at)}</td>
                </tr>
              ),
            )}
          </tbody>
        </table>
      )}
      {users.data && (
        <ListControls
          total={users.data.total}
          limit={PAGE}
          offset={offset}
          onOffset={(o) => setFilter("offset", o ? String(o) : "")}
        />
      )}
    </>
  );
}

/** One user's role and state, changed in place and saved with the version read. */
function UserEditRow({ user, isMe, onSaved }: { user: User; isMe: boolean; onSaved: (text: string) => void }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<UserEditValues>(() => userEditOf(user));
  const update = useMutation({
    ...updateUserMutation(user.id),
    onSuccess: (saved) => {
      onSaved(savedMessage(saved.revoked_api_token_ids ?? []));
      void queryClient.invalidateQueries({ queryKey: userKeys.all });
    },
  });
  const body = userPatchBody(values, user);
  const warning = editWarning(values, user);
  const unchanged = isUnchangedEdit(body);

  /** After a 409: fetch the users as they are now; the row restarts from its user (keyed by version). */
  function reload() {
    update.reset();
    void queryClient.invalidateQueries({ queryKey: userKeys.all });
  }

  const who = user.email;
  return (
    <>
      <tr>
        <td>
          {who}
          {isMe && <span className="muted"> (you)</span>}
        </td>
        <td>
          <select
            aria-label={`Role of ${who}`}
            value={values.role}
            onChange={(e) => setValues((old) => ({ ...old, role: e.target.value as Role }))}
          >
            {ROLES.map((r) => (
              <option key={r} value={r}>
                {roleName[r]}
              </option>
            ))}
          </select>
        </td>
        <td>
          <input
            type="checkbox"
            aria-label={`${who} is active`}
            checked={values.isActive}
            onChange={(e) => setValues((old) => ({ ...old, isActive: e.target.checked }))}
          />{" "}
          {values.isActive ? "Active" : "Deactivated"}
        </td>
        <td className="nowrap">{formatUtc(user.created_at)}</td>
        <td className="nowrap">
          <button
            type="button"
            className="small"
            aria-label={`Save ${who}`}
            disabled={unchanged || update.isPending}
            onClick={() => update.mutate(body)}
          >
            {update.isPending ? "Saving…" : "Save"}
          </button>
          {!unchanged && (
            <>
              {" "}
              <button
                type="button"
                className="secondary small"
                aria-label={`Undo the changes to ${who}`}
                onClick={() => {
                  update.reset();
                  setValues(userEditOf(user));
                }}
              >
                Undo
              </button>
            </>
          )}
        </td>
      </tr>
      {(update.error || (warning && !unchanged)) && (
        <tr>
          <td colSpan={5}>
            {warning && !unchanged && !update.error && <p className="warning">{warning}</p>}
            <SaveError error={update.error} title={`${who} was not saved`} onReload={reload} />
          </td>
        </tr>
      )}
    </>
  );
}

/** A new account: the server's message at the field it names (email taken, password too short). */
function NewUserForm({ onCreated }: { onCreated: (text: string) => void }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<UserFormValues>(emptyUserForm);
  const set = (patch: Partial<UserFormValues>) => setValues((old) => ({ ...old, ...patch }));
  const create = useMutation({
    ...createUserMutation(),
    onSuccess: (user) => {
      void queryClient.invalidateQueries({ queryKey: userKeys.all });
      setValues(emptyUserForm());
      onCreated(`${user.email} was created (${roleName[user.role]}); they can log in now.`);
    },
  });
  const messages = fieldMessages(create.error);
  const passwordError = messageFor(messages, "password");
  const roleError = messageFor(messages, "role");

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(userCreateBody(values));
  }

  return (
    <section aria-labelledby="new-user-heading" className="card">
      <h2 id="new-user-heading">New user</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <TextField
          id="new-user-email"
          label="Email"
          value={values.email}
          onChange={(email) => set({ email })}
          error={messageFor(messages, "email")}
          required
        />
        <label htmlFor="new-user-role">Role</label>
        <div>
          <select
            id="new-user-role"
            value={values.role}
            onChange={(e) => set({ role: e.target.value as Role })}
            {...invalidProps("new-user-role", roleError)}
          >
            {ROLES.map((r) => (
              <option key={r} value={r}>
                {roleName[r]}
              </option>
            ))}
          </select>
          <FieldError id="new-user-role" message={roleError} />
        </div>
        <label htmlFor="new-user-password">Password</label>
        <div>
          <input
            id="new-user-password"
            type="password"
            autoComplete="new-password"
            className="wide"
            value={values.password}
            onChange={(e) => set({ password: e.target.value })}
            aria-required
            {...(passwordError
              ? { "aria-invalid": true, "aria-describedby": "new-user-password-hint new-user-password-error" }
              : { "aria-describedby": "new-user-password-hint" })}
          />
          <p id="new-user-password-hint" className="hint">
            At least {MIN_PASSWORD_LENGTH} characters. Stored only as a hash: give it to the user yourself.
          </p>
          <FieldError id="new-user-password" message={passwordError} />
        </div>
        <div className="span">
          <ErrorMessage error={create.error} title="The user was not created" />
          <button type="submit" disabled={create.isPending}>
            {create.isPending ? "Creating…" : "Create user"}
          </button>
        </div>
      </form>
    </section>
  );
}
