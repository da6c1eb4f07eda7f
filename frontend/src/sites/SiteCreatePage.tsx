import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, useNavigate } from "react-router-dom";

import { fieldMessages } from "../api/errors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { createSiteMutation, siteKeys } from "./queries";
import { SiteFields } from "./SiteFields";
import { emptySiteForm, siteCreateBody, type SiteFormValues } from "./siteForm";

export function SiteCreatePage() {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [values, setValues] = useState<SiteFormValues>(emptySiteForm);
  const create = useMutation({
    ...createSiteMutation(),
    onSuccess: (site) => {
      void queryClient.invalidateQueries({ queryKey: siteKeys.all });
      navigate(`/sites/${site.id}`);
    },
  });
  const messages = fieldMessages(create.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(siteCreateBody(values));
  }

  return (
    <>
      <p className="breadcrumb">
        <Link to="/sites">Sites</Link>
      </p>
      <h1>New site</h1>
      <section className="card" aria-label="New site">
        <form onSubmit={submit} noValidate className="form grid">
          <SiteFields idPrefix="site" values={values} set={(patch) => setValues((old) => ({ ...old, ...patch }))}
                      messages={messages} />
          <div className="span">
            <ErrorMessage error={create.error} title="The site was not created" />
            <button type="submit" disabled={create.isPending}>
              {create.isPending ? "Creating…" : "Create site"}
            </button>
          </div>
        </form>
      </section>
    </>
  );
}
