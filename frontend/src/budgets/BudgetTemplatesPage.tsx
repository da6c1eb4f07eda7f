/**
 * The uncertainty budget templates: per procedure the newest version's rows (what a new run's
 * budget starts from), its version history, and for reviewers an editor that saves a new
 * version based on the one read (someone else saved first: 409, Reload).
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { useId, useState } from "react";

import { meQuery } from "../auth/queries";
import { canReview } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { procedureName, PROCEDURES } from "../runs/procedures";
import { BudgetEditor } from "./BudgetEditor";
import type { BudgetRowLike } from "./budgetRows";
import { BudgetRowsTable } from "./BudgetRowsTable";
import {
  budgetKeys,
  type BudgetProcedure,
  type BudgetTemplate,
  type BudgetTemplateCreate,
  budgetTemplatesQuery,
  createBudgetTemplateMutation,
} from "./queries";

/** The procedures in the order the start form lists them. */
const rank = (procedure: string) => {
  const i = (PROCEDURES as readonly string[]).indexOf(procedure);
  return i < 0 ? PROCEDURES.length : i;
};

const nameOf = (procedure: string) => (procedureName as Record<string, string | undefined>)[procedure] ?? procedure;

export function BudgetTemplatesPage() {
  const templates = useQuery(budgetTemplatesQuery());
  const me = useQuery(meQuery());
  const reviewer = canReview(me.data?.role);

  return (
    <>
      <h1>Budget templates</h1>
      <p className="muted">
        The rows each procedure's uncertainty budget starts from. A run's budget takes the newest version and
        fills in its instruments, certificates in force and site; it can be edited until the run is solved.
        {!reviewer && " Reviewers edit the templates."}
      </p>
      {templates.isPending && <Loading what="the budget templates" />}
      <ErrorMessage error={templates.error} title="Could not load the budget templates" />
      {templates.data && templates.data.items.length === 0 && <p>No templates.</p>}
      {[...(templates.data?.items ?? [])].sort((a, b) => rank(a.procedure) - rank(b.procedure)).map((t) => (
        <TemplateSection key={t.procedure} template={t} reviewer={reviewer} />
      ))}
    </>
  );
}

function TemplateSection({ template, reviewer }: { template: BudgetTemplate; reviewer: boolean }) {
  const headingId = useId();
  const queryClient = useQueryClient();
  const [editing, setEditing] = useState(false);
  const save = useMutation({
    ...createBudgetTemplateMutation(),
    onSuccess: () => {
      setEditing(false);
      void queryClient.invalidateQueries({ queryKey: budgetKeys.templates });
    },
  });

  function onSave(rows: BudgetRowLike[], note: string) {
    save.mutate({
      procedure: template.procedure,
      name: template.name,
      rows,
      note,
      based_on_version: template.version,
    } as BudgetTemplateCreate);
  }

  function reload() {
    save.reset();
    setEditing(false);
    void queryClient.invalidateQueries({ queryKey: budgetKeys.templates });
  }

  return (
    <section aria-labelledby={headingId} className="card">
      <h2 id={headingId}>{nameOf(template.procedure)}</h2>
      <p className="muted">
        {template.name} · version {template.version}
        {template.created_by_email ? `, by ${template.created_by_email}` : " (built in)"}, {formatUtc(template.created_at)}
        {template.note && <> · {template.note}</>}
      </p>
      {editing ? (
        <BudgetEditor
          idPrefix={`template-${template.procedure}`}
          rows={template.rows as BudgetRowLike[]}
          template
          saveLabel={`Save as version ${template.version + 1}`}
          pending={save.isPending}
          error={save.error}
          onSave={onSave}
          onCancel={() => {
            save.reset();
            setEditing(false);
          }}
          onReload={reload}
        />
      ) : (
        <>
          <BudgetRowsTable rows={template.rows as BudgetRowLike[]} caption={`${nameOf(template.procedure)} template rows`} />
          {reviewer && (
            <button type="button" className="secondary" onClick={() => setEditing(true)}>
              Edit the {nameOf(template.procedure).toLowerCase()} template
            </button>
          )}
        </>
      )}
      <TemplateHistory procedure={template.procedure} />
    </section>
  );
}

/** Every version of one procedure's template, fetched when opened. */
function TemplateHistory({ procedure }: { procedure: BudgetProcedure }) {
  const [open, setOpen] = useState(false);
  const versions = useQuery({ ...budgetTemplatesQuery(procedure, true), enabled: open });
  const items = [...(versions.data?.items ?? [])].sort((a, b) => b.version - a.version);
  return (
    <details className="advanced history" onToggle={(e) => setOpen(e.currentTarget.open)}>
      <summary>Version history</summary>
      {versions.isPending && open && <p className="muted">Loading…</p>}
      {versions.error && <ErrorMessage error={versions.error} title="Could not load the versions" />}
      {items.length > 0 && (
        <table>
          <thead>
            <tr>
              <th scope="col">Version</th>
              <th scope="col">By</th>
              <th scope="col">When (UTC)</th>
              <th scope="col">Rows</th>
              <th scope="col">Note</th>
            </tr>
          </thead>
          <tbody>
            {items.map((v) => (
              <tr key={v.id}>
                <th scope="row">{v.version}</th>
                <td>{v.created_by_email ?? "built in"}</td>
                <td className="nowrap">{formatUtc(v.created_at)}</td>
                <td>{(v.rows as BudgetRowLike[]).map((r) => r.quantity).join(", ")}</td>
                <td>{v.note}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </details>
  );
}
