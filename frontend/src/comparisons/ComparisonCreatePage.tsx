import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, useNavigate } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { plainMessage } from "../instruments/formErrors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { TextField } from "../layout/TextField";
import { comparisonBody, type ComparisonForm, emptyComparisonForm } from "./entryForm";
import { comparisonKeys, createComparisonMutation } from "./queries";

export function ComparisonCreatePage() {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [values, setValues] = useState<ComparisonForm>(emptyComparisonForm);
  const create = useMutation({
    ...createComparisonMutation(),
    onSuccess: (comparison) => {
      void queryClient.invalidateQueries({ queryKey: comparisonKeys.all });
      queryClient.setQueryData(comparisonKeys.detail(comparison.id), comparison);
      navigate(`/comparisons/${comparison.id}`);
    },
  });
  const messages = fieldMessages(create.error);
  const error = (field: string) => plainMessage(messageFor(messages, field));
  const set = (patch: Partial<ComparisonForm>) => setValues((old) => ({ ...old, ...patch }));

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(comparisonBody(values));
  }

  return (
    <>
      <p className="breadcrumb">
        <Link to="/comparisons">Comparisons</Link>
      </p>
      <h1>New comparison</h1>
      <section className="card" aria-label="New comparison">
        <form onSubmit={submit} noValidate className="form grid">
          <TextField id="comparison-title" label="Title" value={values.title} required onChange={(title) => set({ title })}
                     error={error("title")} hint="e.g. PTB Braunschweig: coil constants, scalar vs NMR" />
          <TextField id="comparison-quantity" label="Quantity" value={values.quantity} required
                     onChange={(quantity) => set({ quantity })} error={error("quantity")} />
          <TextField id="comparison-unit" label="Unit" value={values.unit} required onChange={(unit) => set({ unit })}
                     error={error("unit")} hint="every entry's value and uncertainty is in this unit" />
          <TextField id="comparison-description" label="Description" value={values.description} multiline
                     onChange={(description) => set({ description })} error={error("description")} />
          <div className="span">
            <p className="hint">Entries are added on the comparison's page, one by one or from a CSV file.</p>
            <ErrorMessage error={create.error} title="The comparison was not created" />
            <button type="submit" disabled={create.isPending}>
              {create.isPending ? "Creating…" : "Create comparison"}
            </button>
          </div>
        </form>
      </section>
    </>
  );
}
