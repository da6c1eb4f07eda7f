"""Review of solved runs, four eyes: the technician submits, a second person approves or
returns it with comments. Approving a coil-constant or orthogonality run makes the coil
system's next parameter version."""

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.auth.models import User
from gausslab.errors import Conflict, Invalid
from gausslab.lab import service as lab
from gausslab.lab.models import CoilParameterSet
from gausslab.lab.schemas import ParameterSetFromRuns
from gausslab.reviews.models import ReviewAction, RunReview
from gausslab.runs import service as runs
from gausslab.runs.models import Procedure, Run, RunState

#: procedures whose approved result becomes a coil-system parameter
SETS_PARAMETERS = {Procedure.coil_constant, Procedure.orthogonality}


def reviews_query(run_id: int):
    return select(RunReview).where(RunReview.run_id == run_id).order_by(RunReview.id)


def _expect(run: Run, state: RunState, doing: str) -> None:
    if run.state != state:
        raise Conflict(f"run {run.id} is {run.state}; only a {state} run can be {doing}")


def _review(session: Session, run: Run, action: ReviewAction, actor: User, comment: str,
            state: RunState) -> RunReview:
    review = RunReview(run_id=run.id, action=action, actor=actor, comment=comment)
    session.add(review)
    runs.transition(session, run, state, actor=actor)
    session.flush()
    return review


def submit(session: Session, run_id: int, *, actor: User, comment: str) -> RunReview:
    run = runs.get_run(session, run_id)
    _expect(run, RunState.solved, "submitted for review")
    if run.result is None:
        raise Invalid(f"run {run_id} has no result to review")
    return _review(session, run, ReviewAction.submit, actor, comment, RunState.submitted)


def _four_eyes(session: Session, run: Run, actor: User, doing: str) -> None:
    submitter = session.scalar(reviews_query(run.id).where(
        RunReview.action == ReviewAction.submit).order_by(None).order_by(RunReview.id.desc()))
    if actor.id == run.operator_id or (submitter is not None and actor.id == submitter.actor_id):
        raise Invalid(f"run {run.id} was operated or submitted by {actor.email}; a second "
                      f"person must {doing} it (four eyes)")


def approve(session: Session, run_id: int, *, actor: User, comment: str
            ) -> tuple[RunReview, CoilParameterSet | None]:
    run = runs.get_run(session, run_id)
    _expect(run, RunState.submitted, "approved")
    _four_eyes(session, run, actor, "approve")
    parameter_set = None
    if run.procedure in SETS_PARAMETERS:
        parameter_set = lab.parameter_set_from_runs(
            session, run.coil_system_id,
            ParameterSetFromRuns(run_ids=[run.id], note=comment or f"approved run {run.id}"),
            actor=actor)
    return _review(session, run, ReviewAction.approve, actor, comment,
                   RunState.approved), parameter_set


def return_for_rework(session: Session, run_id: int, *, actor: User, comment: str) -> RunReview:
    run = runs.get_run(session, run_id)
    _expect(run, RunState.submitted, "returned")
    _four_eyes(session, run, actor, "return")
    return _review(session, run, ReviewAction.return_, actor, comment, RunState.solved)
