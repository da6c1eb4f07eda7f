/**
 * Review of a solved run, four eyes: the technician submits it (optionally with a comment), a
 * second person approves it or returns it with a comment saying what to look at. The server
 * decides who may; its refusals (e.g. the four-eyes 422) are shown as they are. An approved
 * coil-constant or orthogonality result is the coil system's next parameter version.
 */
import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useId, useState } from "react";
import { Link } from "react-router-dom";

import type { Schemas } from "../api/client";
import { errorMessage } from "../api/errors";
import { meQuery } from "../auth/queries";
import { formatUtc } from "../format/quantity";
import { coilSystemKeys, parameterSetsQuery } from "../lab/queries";
import { ErrorMessage } from "../layout/ErrorMessage";
import { runKeys } from "../runs/queries";
import { StateBadge } from "../runs/StateBadge";
import { approveRunMutation, type RunReview, returnRunMutation, reviewKeys, reviewsQuery, submitRunMutation } from "./queries";
import { reviewActions } from "./visibility";

type Run = Schemas["RunRead"];

const ACTION_TEXT: Record<RunReview["action"], string> = {
  submit: "submitted for review",
  approve: "approved",
  return: "returned for rework",
};

const STATE_TEXT: Partial<Record<Run["state"], string>> = {
  solved: "Solved: the technician submits the result for review when it is ready.",
  submitted: "Awaiting review: a second person (reviewer or signer) approves the result or returns it with comments.",
  approved: "Approved by a second person.",
};

/** Procedures whose approval makes the coil system's next parameter version. */
const SETS_PARAMETERS: ReadonlySet<Run["procedure"]> = new Set(["coil_constant", "orthogonality"]);

export function ReviewPanel({ run }: { run: Run }) {
  const queryClient = useQueryClient();
  const me = useQuery(meQuery());
  const reviews = useQuery(reviewsQuery(run.id));
  const actions = reviewActions(me.data?.role, run.state);
  const [approvedVersion, setApprovedVersion] = useState<number | null>(null);

  function refresh() {
    void queryClient.invalidateQueries({ queryKey: runKeys.detail(run.id), exact: true });
    void queryClient.invalidateQueries({ queryKey: reviewKeys.run(run.id) });
    void queryClient.invalidateQueries({ queryKey: ["audit"] });
  }

  return (
    <section aria-labelledby="review-heading" className="card">
      <h2 id="review-heading">Review</h2>
      <p>
        <StateBadge state={run.state} /> <span className="muted">{STATE_TEXT[run.state]}</span>
      </p>
      {run.state === "approved" && SETS_PARAMETERS.has(run.procedure) && (
        <ParameterVersion run={run} version={approvedVersion} />
      )}
      {actions.submit && <SubmitForm run={run} onDone={refresh} />}
      {actions.decide && (
        <DecideForm
          run={run}
          onDone={(version) => {
            setApprovedVersion(version);
            void queryClient.invalidateQueries({ queryKey: coilSystemKeys.parameterSets(run.coil_system_id) });
            refresh();
          }}
        />
      )}
      <ReviewHistory reviews={reviews.data?.items} error={reviews.error} />
    </section>
  );
}

/** "Coil system parameter version 4", linking to the coil system. */
function ParameterVersion({ run, version }: { run: Run; version: number | null }) {
  const sets = useQuery({ ...parameterSetsQuery(run.coil_system_id), enabled: version === null });
  const found = version ?? sets.data?.items.find((set) => set.source_run_ids.includes(run.id))?.version ?? null;
  if (found === null) return null;
  return (
    <p>
      The result is{" "}
      <Link to={`/coil-systems/${run.coil_system_id}`}>coil system parameter version {found}</Link>.
    </p>
  );
}

function SubmitForm({ run, onDone }: { run: Run; onDone: () => void }) {
  const id = useId();
  const [comment, setComment] = useState("");
  const submit = useMutation({
    ...submitRunMutation(run.id),
    onSuccess: () => {
      setComment("");
      onDone();
    },
  });

  function send(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    submit.mutate(comment.trim());
  }

  return (
    <form onSubmit={send} className="form review-form" aria-label="Submit for review">
      <label htmlFor={`${id}-comment`}>Comment for the reviewer (optional)</label>
      <textarea id={`${id}-comment`} rows={2} value={comment} onChange={(e) => setComment(e.target.value)} />
      <ErrorMessage error={submit.error} title="The run was not submitted" />
      <div className="actions">
        <button type="submit" disabled={submit.isPending}>
          {submit.isPending ? "Submitting…" : "Submit for review"}
        </button>
      </div>
    </form>
  );
}

function DecideForm({ run, onDone }: { run: Run; onDone: (version: number | null) => void }) {
  const id = useId();
  const [comment, setComment] = useState("");
  const [missing, setMissing] = useState(false);
  const approve = useMutation({
    ...approveRunMutation(run.id),
    onSuccess: (approval) => onDone(approval.parameter_set_version ?? null),
  });
  const giveBack = useMutation({ ...returnRunMutation(run.id), onSuccess: () => onDone(null) });
  const pending = approve.isPending || giveBack.isPending;
  const error = approve.error ?? giveBack.error;

  function sendApprove(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    setMissing(false);
    giveBack.reset();
    approve.mutate(comment.trim());
  }

  function sendReturn() {
    approve.reset();
    if (!comment.trim()) {
      setMissing(true);
      return;
    }
    setMissing(false);
    giveBack.mutate(comment.trim());
  }

  return (
    <form onSubmit={sendApprove} className="form review-form" aria-label="Approve or return">
      <label htmlFor={`${id}-comment`}>Review comment</label>
      <textarea
        id={`${id}-comment`}
        rows={3}
        value={comment}
        onChange={(e) => setComment(e.target.value)}
        aria-describedby={`${id}-hint`}
        aria-invalid={missing || undefined}
      />
      <p id={`${id}-hint`} className="hint">
        Optional to approve; required to return: it tells the technician what to look at.
      </p>
      {missing && (
        <div role="alert" className="alert">
          <strong>The run was not returned: </strong>write a comment that says what must be looked at.
        </div>
      )}
      {error && (
        <div role="alert" className="alert">
          <strong>{approve.error ? "The run was not approved" : "The run was not returned"}: </strong>
          {errorMessage(error)}
        </div>
      )}
      <div className="actions">
        <button type="submit" disabled={pending}>
          {approve.isPending ? "Approving…" : "Approve"}
        </button>
        <button type="button" className="secondary" onClick={sendReturn} disabled={pending}>
          {giveBack.isPending ? "Returning…" : "Return"}
        </button>
      </div>
    </form>
  );
}

function ReviewHistory({ reviews, error }: { reviews: RunReview[] | undefined; error: unknown }) {
  if (error) return <p className="muted">The review history could not be loaded: {errorMessage(error)}</p>;
  if (!reviews || reviews.length === 0) return null;
  return (
    <table>
      <caption className="caption">Review history, oldest first</caption>
      <thead>
        <tr>
          <th scope="col">When (UTC)</th>
          <th scope="col">Who</th>
          <th scope="col">Action</th>
          <th scope="col">Comment</th>
        </tr>
      </thead>
      <tbody>
        {reviews.map((review) => (
          <tr key={review.id}>
            <td className="nowrap">{formatUtc(review.at)}</td>
            <td>{review.actor_email}</td>
            <td>{ACTION_TEXT[review.action]}</td>
            <td>{review.comment || <span className="muted">—</span>}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}
