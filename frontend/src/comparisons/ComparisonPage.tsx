/**
 * One comparison: per measurand the table of each laboratory's value, U at k = 2, difference
 * from the reference, E_n and whether it is satisfactory, and the overlap chart (thesis Figs
 * 22, 30, 31); adding an entry, importing another laboratory's results from CSV, and the
 * report as PDF.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useId, useMemo, useState } from "react";
import { Link, useParams } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { saveBlob } from "../certificates/download";
import { formatUtc } from "../format/quantity";
import { plainMessage } from "../instruments/formErrors";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { FieldError, invalidProps, NumberField } from "../layout/FormFields";
import { TextField } from "../layout/TextField";
import { formatDetailNumber } from "../runs/resultDetails";
import { emptyEntryForm, entryBody, type EntryForm } from "./entryForm";
import { OverlapChart } from "./OverlapChart";
import { formatSigned, overlapSeries, type OverlapSeries } from "./overlap";
import {
  addEntryMutation,
  type ComparisonDetail,
  comparisonKeys,
  comparisonQuery,
  fetchComparisonReport,
  importEntriesMutation,
} from "./queries";

export function ComparisonPage() {
  const id = Number(useParams().comparisonId);
  const comparison = useQuery(comparisonQuery(id));
  const me = useQuery(meQuery());
  const report = useMutation({
    mutationFn: async () => saveBlob(await fetchComparisonReport(id), `comparison-${id}.pdf`),
  });
  const data = comparison.data;
  const series = useMemo(
    () => (data ? data.measurands.map((m) => overlapSeries(m, data.entries)) : []),
    [data],
  );

  if (comparison.isPending) return <Loading what={`comparison ${id}`} />;
  if (comparison.error) return <ErrorMessage error={comparison.error} title={`Could not load comparison ${id}`} />;
  const c = comparison.data;

  return (
    <>
      <p className="breadcrumb">
        <Link to="/comparisons">Comparisons</Link>
      </p>
      <h1>{c.title}</h1>
      <dl className="facts">
        <dt>Quantity</dt>
        <dd>
          {c.quantity} ({c.unit})
        </dd>
        <dt>Created</dt>
        <dd>{formatUtc(c.created_at)}</dd>
        <dt>Entries</dt>
        <dd>{c.entries.length}</dd>
      </dl>
      {c.description && <p>{c.description}</p>}
      <p className="muted">
        E<sub>n</sub> = (x − x<sub>ref</sub>)/√(U² + U<sub>ref</sub>²) with both expanded uncertainties at k = 2 (a
        result stated at another k is brought to k = 2 through its standard uncertainty); |E<sub>n</sub>| ≤ 1 is
        satisfactory.
      </p>
      <div className="actions">
        <button type="button" className="secondary" disabled={report.isPending} onClick={() => report.mutate()}>
          {report.isPending ? "Preparing the report…" : "Download report (PDF)"}
        </button>
      </div>
      <ErrorMessage error={report.error} title="The report could not be downloaded" />

      {series.length === 0 && <p>No entries yet.</p>}
      {series.map((s) => (
        <MeasurandSection key={s.measurand} series={s} unit={c.unit} entries={c.entries} />
      ))}

      {canOperate(me.data?.role) && (
        <>
          <AddEntryForm comparison={c} />
          <ImportForm comparison={c} />
        </>
      )}
    </>
  );
}

function MeasurandSection({ series, unit, entries }: { series: OverlapSeries; unit: string; entries: ComparisonDetail["entries"] }) {
  const headingId = useId();
  const notes = new Map(entries.filter((e) => e.measurand === series.measurand).map((e) => [`${e.laboratory}|${e.method}`, e]));
  return (
    <section aria-labelledby={headingId} className="card">
      <h2 id={headingId}>{series.measurand}</h2>
      {!series.hasReference && (
        <p className="warning">No entry is marked as the reference of this measurand: E<sub>n</sub> cannot be computed.</p>
      )}
      <div className="table-scroll">
        <table>
          <caption className="visually-hidden">{series.measurand}: each laboratory against the reference</caption>
          <thead>
            <tr>
              <th scope="col">Laboratory</th>
              <th scope="col">Method</th>
              <th scope="col" className="num">Value ({unit})</th>
              <th scope="col" className="num">U, k = 2 ({unit})</th>
              <th scope="col" className="num">Difference ({unit})</th>
              <th scope="col" className="num">E<sub>n</sub></th>
              <th scope="col">Satisfactory</th>
            </tr>
          </thead>
          <tbody>
            {series.points.map((p) => {
              const entry = notes.get(`${p.laboratory}|${p.method}`);
              return (
                <tr key={p.label}>
                  <th scope="row">
                    {p.laboratory}
                    {entry?.run_id != null && (
                      <div className="hint">
                        <Link to={`/runs/${entry.run_id}`}>run {entry.run_id}</Link>
                      </div>
                    )}
                  </th>
                  <td>
                    {p.method}
                    {entry?.note && <div className="hint">{entry.note}</div>}
                  </td>
                  <td className="num">{formatDetailNumber(p.value)}</td>
                  <td className="num">{formatDetailNumber(p.expandedK2)}</td>
                  <td className="num">{p.isReference || !series.hasReference ? "—" : formatDetailNumber(p.difference)}</td>
                  <td className="num">{p.normalisedError === null ? "—" : formatSigned(p.normalisedError)}</td>
                  <td>
                    {p.isReference ? (
                      <span className="badge">reference</span>
                    ) : p.satisfactory === null ? (
                      "—"
                    ) : p.satisfactory ? (
                      <span className="badge calibration-ok">yes</span>
                    ) : (
                      <span className="badge calibration-alert">no</span>
                    )}
                  </td>
                </tr>
              );
            })}
          </tbody>
        </table>
      </div>
      <OverlapChart series={series} unit={unit} />
    </section>
  );
}

function AddEntryForm({ comparison }: { comparison: ComparisonDetail }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<EntryForm>(emptyEntryForm);
  const [added, setAdded] = useState<string | null>(null);
  const add = useMutation({
    ...addEntryMutation(comparison.id),
    onSuccess: (entry) => {
      setAdded(`Entry added: ${entry.laboratory}, ${entry.measurand}, ${formatDetailNumber(entry.value)} ${comparison.unit}.`);
      setValues((old) => ({ ...emptyEntryForm, measurand: old.measurand }));
      void queryClient.invalidateQueries({ queryKey: comparisonKeys.detail(comparison.id) });
    },
  });
  const messages = fieldMessages(add.error);
  // the body's own fields ("value"), and the server's checks across fields ("entry.value: …")
  const error = (field: string) =>
    plainMessage(messageFor(messages, field) ?? messageFor(messages, `entry.${field}`));
  const set = (patch: Partial<EntryForm>) => setValues((old) => ({ ...old, ...patch }));
  const measurands = [...new Set(comparison.entries.map((e) => e.measurand))];

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setAdded(null);
    add.mutate(entryBody(values));
  }

  return (
    <section aria-labelledby="add-entry-heading" className="card">
      <h2 id="add-entry-heading">Add an entry</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <TextField id="entry-measurand" label="Measurand" value={values.measurand} required
                   onChange={(measurand) => set({ measurand })} error={error("measurand")}
                   hint={measurands.length ? `This comparison's: ${measurands.join(", ")}` : "e.g. X (N-S)"} />
        <TextField id="entry-laboratory" label="Laboratory" value={values.laboratory} required
                   onChange={(laboratory) => set({ laboratory })} error={error("laboratory")} />
        <TextField id="entry-method" label="Method" value={values.method} required onChange={(method) => set({ method })}
                   error={error("method")} />
        <NumberField id="entry-value" label="Value" unit={comparison.unit} value={values.value}
                     onChange={(value) => set({ value })} error={error("value")}
                     hint="Blank with a run number: our run's result." />
        <NumberField id="entry-uncertainty" label="Expanded uncertainty U" unit={comparison.unit}
                     value={values.expandedUncertainty} onChange={(expandedUncertainty) => set({ expandedUncertainty })}
                     error={error("expanded_uncertainty")} />
        <NumberField id="entry-k" label="Coverage factor k" unit="" value={values.coverageFactor}
                     onChange={(coverageFactor) => set({ coverageFactor })} error={error("coverage_factor")}
                     hint="As stated with U (1 for a standard uncertainty)." />
        <NumberField id="entry-run" label="Our run (number)" unit="" value={values.runId}
                     onChange={(runId) => set({ runId })} error={error("run_id")} />
        <label htmlFor="entry-reference">Reference</label>
        <div className="choices">
          <input id="entry-reference" type="checkbox" checked={values.isReference}
                 onChange={(e) => set({ isReference: e.target.checked })}
                 aria-describedby="entry-reference-hint" {...invalidProps("entry-reference", error("is_reference"))} />
          <p id="entry-reference-hint" className="hint">The result the others are compared with (one per measurand).</p>
          <FieldError id="entry-reference" message={error("is_reference")} />
        </div>
        <TextField id="entry-note" label="Note" value={values.note} onChange={(note) => set({ note })} error={error("note")} />
        <div className="span">
          <ErrorMessage error={add.error} title="The entry was not added" />
          {added && <p role="status" className="notice">{added}</p>}
          <button type="submit" disabled={add.isPending}>
            {add.isPending ? "Adding…" : "Add entry"}
          </button>
        </div>
      </form>
    </section>
  );
}

function ImportForm({ comparison }: { comparison: ComparisonDetail }) {
  const queryClient = useQueryClient();
  const [file, setFile] = useState<File | null>(null);
  const [imported, setImported] = useState<string | null>(null);
  const upload = useMutation({
    ...importEntriesMutation(comparison.id),
    onSuccess: (detail) => {
      const count = detail.entries.length - comparison.entries.length;
      setImported(`${count} ${count === 1 ? "entry" : "entries"} imported from ${file?.name ?? "the file"}.`);
      queryClient.setQueryData(comparisonKeys.detail(comparison.id), detail);
    },
  });

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setImported(null);
    if (file) upload.mutate(file);
  }

  return (
    <section aria-labelledby="import-heading" className="card">
      <h2 id="import-heading">Import entries from CSV</h2>
      <p className="muted">
        A header line <code>measurand,laboratory,method,value,expanded_uncertainty</code>, optionally followed by{" "}
        <code>coverage_factor,is_reference,note</code>; one entry per line, values in {comparison.unit}. Every row is
        imported, or none: a bad row is named with its line.
      </p>
      <form onSubmit={submit} className="form attach">
        <label htmlFor="import-file">CSV file</label>
        <input id="import-file" type="file" accept=".csv,text/csv" onChange={(e) => setFile(e.target.files?.[0] ?? null)} />
        <ErrorMessage error={upload.error} title="Nothing was imported" />
        {imported && <p role="status" className="notice">{imported}</p>}
        <button type="submit" disabled={!file || upload.isPending}>
          {upload.isPending ? "Importing…" : "Import CSV"}
        </button>
      </form>
    </section>
  );
}
