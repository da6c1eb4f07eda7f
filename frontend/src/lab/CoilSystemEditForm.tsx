/** The coil system's name, description, site and geometry, edited with the version read (a stale one: 409, Reload). */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";

import { fieldMessages, messageFor } from "../api/errors";
import { SaveError } from "../layout/SaveError";
import { TextField } from "../layout/TextField";
import { siteKeys } from "../sites/queries";
import { type CoilSystemEditValues, coilSystemEditOf, coilSystemPatchBody, kindLabel } from "./coilSystemForm";
import { GeometryFields, SiteSelect } from "./GeometryFields";
import { type CoilSystem, coilSystemKeys, type CoilSystemUpdate, updateCoilSystemMutation } from "./queries";

/** Mount it keyed by the system's version: after a save or a reload it starts from the record as it is. */
export function CoilSystemEditForm({ system }: { system: CoilSystem }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<CoilSystemEditValues>(() => coilSystemEditOf(system));
  const set = (patch: Partial<CoilSystemEditValues>) => setValues((old) => ({ ...old, ...patch }));
  const update = useMutation({
    ...updateCoilSystemMutation(system.id),
    onSuccess: (updated) => {
      queryClient.setQueryData(coilSystemKeys.detail(system.id), updated);
      void queryClient.invalidateQueries({ queryKey: coilSystemKeys.all });
      void queryClient.invalidateQueries({ queryKey: siteKeys.all });
    },
  });
  const messages = fieldMessages(update.error);
  const body = coilSystemPatchBody(values, system);
  const unchanged = Object.keys(body).length === 1;

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    update.mutate(body as CoilSystemUpdate);
  }

  function reload() {
    update.reset();
    void queryClient.invalidateQueries({ queryKey: coilSystemKeys.detail(system.id) });
  }

  return (
    <section aria-labelledby="coil-edit-heading" className="card">
      <h2 id="coil-edit-heading">Edit the coil system</h2>
      <details className="advanced" open={update.error ? true : undefined}>
        <summary>Name, site and geometry (version {system.version})</summary>
        <form onSubmit={submit} noValidate className="form grid">
          <TextField id="coil-edit-name" label="Name" value={values.name} required
                     onChange={(name) => set({ name })} error={messageFor(messages, "name")} />
          <span className="label">Kind</span>
          <p className="plain-cell">{kindLabel(system.kind)}</p>
          <GeometryFields idPrefix="coil-edit" kind={system.kind} value={values.geometry}
                          onChange={(geometry) => set({ geometry })} messages={messages} />
          <SiteSelect id="coil-edit-site" value={values.siteId} onChange={(siteId) => set({ siteId })}
                      error={messageFor(messages, "site_id")} />
          <TextField id="coil-edit-description" label="Description" value={values.description} multiline
                     onChange={(description) => set({ description })} error={messageFor(messages, "description")} />
          <div className="span">
            <SaveError error={update.error} title="The coil system was not saved" onReload={reload} />
            <button type="submit" disabled={update.isPending || unchanged}>
              {update.isPending ? "Saving…" : "Save changes"}
            </button>
          </div>
        </form>
      </details>
    </section>
  );
}
