/**
 * Import a recorded coil-constant sequence (CSV with time + channel columns, or IAGA-2002;
 * separate instrument logs are merged by timestamp onto the magnetometer's). The server finds
 * the steps in the measured current, stores the run as acquired and queues its solve; its 422
 * message (naming file and line) is shown as it is.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, useNavigate, useSearchParams } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { formatPlain } from "../format/quantity";
import { InstrumentPicker } from "../instruments/InstrumentPicker";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { coilSystemListQuery } from "../lab/queries";
import { IMPORT_DEFAULTS, type ImportFields, importFormData } from "./importForm";
import { importRunMutation, runKeys } from "./queries";
import { FieldError, NumberField } from "../layout/FormFields";

export function ImportRecordPage() {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [search] = useSearchParams();
  const systems = useQuery(coilSystemListQuery());
  const [files, setFiles] = useState<File[]>([]);
  const [instrumentIds, setInstrumentIds] = useState<number[]>([]);
  const [chosen, setChosen] = useState<Partial<ImportFields>>({
    ...IMPORT_DEFAULTS,
    ...(search.get("coil_system") ? { coil_system_id: search.get("coil_system")! } : {}),
  });

  const importRun = useMutation({
    ...importRunMutation(),
    onSuccess: (run) => {
      void queryClient.invalidateQueries({ queryKey: runKeys.all });
      queryClient.setQueryData(runKeys.detail(run.id), run);
      navigate(`/runs/${run.id}`);
    },
  });
  const messages = fieldMessages(importRun.error);

  if (systems.isPending) return <Loading what="coil systems" />;
  if (systems.error) return <ErrorMessage error={systems.error} title="Could not load the coil systems" />;
  const items = systems.data.items;

  // the coil system and axis default to the first ones until chosen
  const system = items.find((s) => String(s.id) === chosen.coil_system_id) ?? items[0];
  const axis = system?.axes.find((a) => a.name === chosen.axis) ?? system?.axes[0];
  const fields: ImportFields = {
    ...IMPORT_DEFAULTS,
    ...chosen,
    coil_system_id: system ? String(system.id) : "",
    axis: axis?.name ?? "",
  };
  const set = (patch: Partial<ImportFields>) => setChosen((old) => ({ ...old, ...patch }));

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    importRun.mutate(importFormData(files, fields, instrumentIds));
  }

  const filesError = messageFor(messages, "files");
  return (
    <>
      <p className="breadcrumb">
        <Link to="/runs">Runs</Link>
      </p>
      <h1>Import a time record</h1>
      <p className="muted">
        A coil-constant sequence recorded elsewhere: CSV files with a <code>time</code> column (UTC)
        and channel columns (<code>field_nt</code>, <code>current_a</code> or <code>voltage_v</code>{" "}
        over a shunt), or IAGA-2002 files. Separate instrument logs are merged by timestamp onto the
        magnetometer&apos;s readings. The zero, +I and −I steps are found in the measured current; the
        run is then solved like an acquired one.
      </p>
      <section aria-labelledby="import-heading" className="card">
        <h2 id="import-heading">Files and sequence</h2>
        {items.length === 0 ? (
          <p>
            There is no coil system to import into. <Link to="/coil-systems">Coil systems</Link>
          </p>
        ) : (
          <form onSubmit={submit} noValidate className="form grid">
            <label htmlFor="import-files">Time-record files</label>
            <div>
              <input
                id="import-files"
                type="file"
                multiple
                accept=".csv,.txt,.iaga,.min,.sec,text/csv,text/plain"
                onChange={(e) => setFiles(Array.from(e.target.files ?? []))}
                aria-describedby={`import-files-hint${filesError ? " import-files-error" : ""}`}
                aria-invalid={filesError ? true : undefined}
              />
              <p id="import-files-hint" className="hint">
                {files.length === 0
                  ? "One file, or one per instrument (magnetometer, ammeter or voltmeter)."
                  : `${files.length} file${files.length > 1 ? "s" : ""}: ${files
                      .map((f) => `${f.name} (${formatBytes(f.size)})`)
                      .join(", ")}`}
              </p>
              <FieldError id="import-files" message={filesError} />
            </div>

            <label htmlFor="import-coil-system">Coil system</label>
            <div>
              <select
                id="import-coil-system"
                className="wide"
                value={fields.coil_system_id}
                onChange={(e) => set({ coil_system_id: e.target.value, axis: "" })}
              >
                {items.map((s) => (
                  <option key={s.id} value={String(s.id)}>
                    {s.name}
                  </option>
                ))}
              </select>
              <FieldError id="import-coil-system" message={messageFor(messages, "coil_system_id")} />
            </div>

            <label htmlFor="import-axis">Axis</label>
            <div>
              <select id="import-axis" value={fields.axis} onChange={(e) => set({ axis: e.target.value })}>
                {system?.axes.map((a) => (
                  <option key={a.id} value={a.name}>
                    {a.name} ({a.orientation})
                  </option>
                ))}
              </select>
              <FieldError id="import-axis" message={messageFor(messages, "axis")} />
            </div>

            <NumberField
              id="import-current"
              label="Current (A)"
              unit="A"
              min={0}
              value={fields.current_a}
              onChange={(current_a) => set({ current_a })}
              hint={`Magnitude of the +I and −I steps${
                axis ? `; maximum current of axis ${axis.name}: ${formatPlain(axis.max_current_a, 4)} A` : ""
              }.`}
              error={messageFor(messages, "current_a")}
            />
            <NumberField
              id="import-dead-band"
              label="Dead band after each switch (s)"
              unit="s"
              value={fields.dead_band_s}
              onChange={(dead_band_s) => set({ dead_band_s })}
              error={messageFor(messages, "dead_band_s")}
            />
            <NumberField
              id="import-drift-limit"
              label="Ambient drift limit (nT)"
              unit="nT"
              value={fields.drift_limit_nt}
              onChange={(drift_limit_nt) => set({ drift_limit_nt })}
              hint="Leave blank to keep every repetition."
              error={messageFor(messages, "drift_limit_nt")}
            />
            <NumberField
              id="import-shunt"
              label="Shunt resistance (Ω)"
              unit="Ω"
              min={0}
              value={fields.shunt_ohm}
              onChange={(shunt_ohm) => set({ shunt_ohm })}
              hint="Only for a record of the shunt voltage (voltage_v): current = voltage / R."
              error={messageFor(messages, "shunt_ohm")}
            />

            <details className="span advanced"
                     open={["max_gap_s", "level_tolerance_a", "min_step_samples"].some((k) => messages[k]) || undefined}>
              <summary>Advanced: merging and step detection</summary>
              <div className="form grid">
                <NumberField
                  id="import-max-gap"
                  label="Largest merge gap (s)"
                  unit="s"
                  value={fields.max_gap_s}
                  onChange={(max_gap_s) => set({ max_gap_s })}
                  hint="Separate logs: the largest time to the nearest reading merged onto a magnetometer reading."
                  error={messageFor(messages, "max_gap_s")}
                />
                <NumberField
                  id="import-level-tolerance"
                  label="Level tolerance (A)"
                  unit="A"
                  value={fields.level_tolerance_a}
                  onChange={(level_tolerance_a) => set({ level_tolerance_a })}
                  hint="A reading belongs to 0, +I or −I within this; blank: 10 % of the current."
                  error={messageFor(messages, "level_tolerance_a")}
                />
                <NumberField
                  id="import-min-step-samples"
                  label="Fewest readings per step"
                  unit=""
                  value={fields.min_step_samples}
                  onChange={(min_step_samples) => set({ min_step_samples })}
                  error={messageFor(messages, "min_step_samples")}
                />
              </div>
            </details>

            <div className="span">
              <InstrumentPicker
                id="import-instruments"
                selected={instrumentIds}
                onChange={setInstrumentIds}
                error={messageFor(messages, "instrument_ids")}
                recordedEarlier
              />
              <ErrorMessage error={importRun.error} title="The time record was not imported" />
              <button type="submit" disabled={importRun.isPending}>
                {importRun.isPending ? "Uploading and importing…" : "Import time record"}
              </button>
              {importRun.isPending && (
                <p role="status" className="muted">
                  Uploading {files.length} file{files.length === 1 ? "" : "s"}; the steps are being found…
                </p>
              )}
            </div>
          </form>
        )}
      </section>
    </>
  );
}

function formatBytes(bytes: number): string {
  if (bytes < 1024) return `${bytes} B`;
  if (bytes < 1024 * 1024) return `${(bytes / 1024).toFixed(1)} kB`;
  return `${(bytes / 1024 / 1024).toFixed(1)} MB`;
}
