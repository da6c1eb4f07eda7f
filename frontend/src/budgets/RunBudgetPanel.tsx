/**
 * A run's uncertainty budget: the rows of its newest version (resolved from the template, the
 * run's instruments, their certificates in force and the site, each saying where it came
 * from), editable until solving starts (a new version based on the one read; stale: 409,
 * Reload), the version history, and — once solved — each row's share of the combined
 * uncertainty as a bar.
 *
 * Loading and load problems are said in plain text: the run page's status and alert roles
 * belong to the run's state.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { useEffect, useRef, useState } from "react";

import type { Schemas } from "../api/client";
import { errorMessage } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatUtc } from "../format/quantity";
import { BudgetEditor } from "./BudgetEditor";
import { type BudgetRowLike, contributionBars, formatSignificant, solvedBudgetSummary } from "./budgetRows";
import { BudgetRowsTable } from "./BudgetRowsTable";
import { budgetKeys, type RunBudgetCreate, runBudgetQuery, runBudgetVersionsQuery, saveRunBudgetMutation } from "./queries";

type Result = Schemas["ResultRead"];

export function RunBudgetPanel({ runId, state, result }: { runId: number; state: string; result: Result | null }) {
  const queryClient = useQueryClient();
  // when solving starts the budget becomes fixed: read it again as the run's state moves on
  const seenState = useRef(state);
  useEffect(() => {
    if (seenState.current === state) return;
    seenState.current = state;
    void queryClient.invalidateQueries({ queryKey: budgetKeys.run(runId) });
  }, [state, runId, queryClient]);
  const budget = useQuery(runBudgetQuery(runId));
  const me = useQuery(meQuery());
  const [editing, setEditing] = useState(false);
  const save = useMutation({
    ...saveRunBudgetMutation(runId),
    onSuccess: (saved) => {
      setEditing(false);
      queryClient.setQueryData(budgetKeys.run(runId), saved);
      void queryClient.invalidateQueries({ queryKey: budgetKeys.runVersions(runId) });
    },
  });
  const solvedBudget = result?.details["budget"];
  const bars = solvedBudget === undefined ? [] : contributionBars(solvedBudget);
  const summary = solvedBudgetSummary(solvedBudget);

  function reload() {
    save.reset();
    setEditing(false);
    void queryClient.invalidateQueries({ queryKey: budgetKeys.run(runId) });
  }

  const data = budget.data;
  const rows = (data?.rows ?? []) as BudgetRowLike[];
  return (
    <section aria-labelledby="budget-heading" className="card">
      <h2 id="budget-heading">Uncertainty budget</h2>
      {budget.isPending && <p className="muted">Loading the budget…</p>}
      {budget.error && <p className="muted">The budget could not be loaded: {errorMessage(budget.error)}</p>}
      {data && (
        <>
          <p className="muted">
            Version {data.version}
            {data.template_version != null && <> from template version {data.template_version}</>}
            {data.created_by_email ? `, by ${data.created_by_email}` : ""}, {formatUtc(data.created_at)}
            {data.note && <> · {data.note}</>}.{" "}
            {data.editable ? "It can be edited until the run is solved." : "The run is solved: its budget is fixed."}
          </p>
          {editing ? (
            <BudgetEditor
              idPrefix={`run-${runId}-budget`}
              rows={rows}
              saveLabel={`Save as version ${data.version + 1}`}
              pending={save.isPending}
              error={save.error}
              onSave={(edited, note) => save.mutate({ version: data.version, rows: edited, note } as RunBudgetCreate)}
              onCancel={() => {
                save.reset();
                setEditing(false);
              }}
              onReload={reload}
            />
          ) : (
            <>
              <BudgetRowsTable rows={rows} caption="Budget rows" />
              {data.editable && canOperate(me.data?.role) && (
                <button type="button" className="secondary" onClick={() => setEditing(true)}>
                  Edit the budget
                </button>
              )}
            </>
          )}
          <BudgetHistory runId={runId} />
        </>
      )}
      {bars.length > 0 && (
        <>
          <h3>Contributions to the combined uncertainty</h3>
          {summary && (
            <p className="muted">
              {summary.version !== null && <>Solved with budget version {summary.version}. </>}
              {summary.combinedU !== null && <>u_c = {formatSignificant(summary.combinedU, 3)} {result?.unit}</>}
              {summary.effectiveDof !== null && (
                <>, ν_eff = {Number.isFinite(summary.effectiveDof) ? formatSignificant(summary.effectiveDof, 3) : "∞"}</>
              )}
              {summary.k !== null && <>, k = {formatSignificant(summary.k, 3)}</>}
              {summary.expandedU !== null && <>, U (95 %) = {formatSignificant(summary.expandedU, 3)} {result?.unit}</>}
              {summary.model && <>. Model: {summary.model}.</>}
            </p>
          )}
          <table className="bars">
            <caption className="visually-hidden">Share of each row in the combined variance</caption>
            <thead>
              <tr>
                <th scope="col">Quantity</th>
                <th scope="col" className="num">Sensitivity</th>
                <th scope="col" className="num">Contribution ({result?.unit})</th>
                <th scope="col">Share of the variance</th>
              </tr>
            </thead>
            <tbody>
              {bars.map((bar) => (
                <tr key={bar.key}>
                  <th scope="row">{bar.label}</th>
                  <td className="num">{bar.sensitivity === null ? "—" : formatSignificant(bar.sensitivity)}</td>
                  <td className="num">{bar.contribution === null ? "—" : formatSignificant(bar.contribution)}</td>
                  <td className="nowrap">
                    <span className="bar-track" aria-hidden="true">
                      <span className="bar-fill" style={{ width: `${Math.min(100, Math.max(0, bar.sharePct))}%` }} />
                    </span>{" "}
                    {bar.sharePct.toFixed(1)} %
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
        </>
      )}
    </section>
  );
}

function BudgetHistory({ runId }: { runId: number }) {
  const [open, setOpen] = useState(false);
  const versions = useQuery({ ...runBudgetVersionsQuery(runId), enabled: open });
  const items = [...(versions.data?.items ?? [])].sort((a, b) => b.version - a.version);
  return (
    <details className="advanced history" onToggle={(e) => setOpen(e.currentTarget.open)}>
      <summary>Budget versions</summary>
      {versions.isPending && open && <p className="muted">Loading…</p>}
      {versions.error && <p className="muted">The versions could not be loaded: {errorMessage(versions.error)}</p>}
      {items.length > 0 && (
        <table>
          <thead>
            <tr>
              <th scope="col">Version</th>
              <th scope="col">By</th>
              <th scope="col">When (UTC)</th>
              <th scope="col">Note</th>
            </tr>
          </thead>
          <tbody>
            {items.map((v) => (
              <tr key={v.id}>
                <th scope="row">{v.version}</th>
                <td>{v.created_by_email ?? "from the template"}</td>
                <td className="nowrap">{formatUtc(v.created_at)}</td>
                <td>{v.note}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </details>
  );
}
