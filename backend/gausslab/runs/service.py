"""Runs: creation with validation before anything is energised, queries, time records."""

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.db import utcnow
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.hardware.gsm19 import RANGE_NT
from gausslab.lab.models import CoilSystem
from gausslab.runs.models import Run, RunEvent, RunState, Sample
from gausslab.runs.schemas import CoilConstantRunCreate

# The ambient field assumed for the range check until sites carry their own ambient vector.
ASSUMED_AMBIENT_NT = 50_000.0
MAX_SAMPLE_PAGE = 20_000


def check_magnetometer_range(*, coil_field_nt: float, ambient_nt: float = ASSUMED_AMBIENT_NT):
    """Refuse a step whose total field could exceed the magnetometer's range.

    Only the upper bound is checked: the lower bound depends on the direction of the
    site's ambient vector, which sites do not carry yet.
    """
    high = RANGE_NT[1]
    if ambient_nt + coil_field_nt > high:
        raise Invalid(
            f"the coil field of about {coil_field_nt:.0f} nT plus an ambient field of "
            f"{ambient_nt:.0f} nT could reach {ambient_nt + coil_field_nt:.0f} nT, above the "
            f"magnetometer's {high:.0f} nT; lower the current"
        )


def create_coil_constant_run(
    session: Session, data: CoilConstantRunCreate, *, operator: User, station: str
) -> Run:
    coil_system = session.get(CoilSystem, data.coil_system_id)
    if coil_system is None:
        raise Invalid(f"coil_system_id: coil system {data.coil_system_id} does not exist")
    axis = coil_system.axis(data.axis)
    if axis is None:
        names = ", ".join(a.name for a in coil_system.axes)
        raise Invalid(f"axis: coil system {coil_system.name!r} has no axis {data.axis!r} ({names})")
    if data.current_a > axis.max_current_a:
        raise Invalid(
            f"current_a: {data.current_a} A is above the maximum current of axis {axis.name} "
            f"({axis.max_current_a} A)"
        )
    check_magnetometer_range(coil_field_nt=axis.approx_constant_nt_per_a * data.current_a)
    run = Run(
        procedure=data.procedure,
        state=RunState.queued,
        coil_system=coil_system,
        axis=axis,
        operator=operator,
        station=station,
        parameters=data.model_dump(mode="json", exclude={"procedure", "coil_system_id", "axis"}),
    )
    session.add(run)
    session.flush()
    audit.record(session, actor=operator, action="create", entity=run,
                 changes={"procedure": run.procedure, "coil_system_id": coil_system.id,
                          "axis": axis.name, **run.parameters})
    return run


def transition(session: Session, run: Run, state: RunState, *, error: str | None = None,
               actor: User | None = None) -> None:
    """Move a run to ``state`` (audited); ``error`` says why a run failed."""
    audit.record(session, actor=actor, action="state", entity=run,
                 changes={"from": run.state, "to": state, **({"error": error} if error else {})})
    run.state = state
    if error is not None:
        run.error = error


ABORTABLE_STATES = {RunState.draft, RunState.queued, RunState.running, RunState.paused}


def request_abort(session: Session, run_id: int, *, actor: User) -> Run:
    """Stop a run: a queued one at once, a running one at the station's next reading."""
    run = get_run(session, run_id)
    if run.state not in ABORTABLE_STATES:
        raise Conflict(
            f"run {run_id} is {run.state}; only a queued, running or paused run can be aborted"
        )
    run.abort_requested_at = run.abort_requested_at or utcnow()
    if run.state in (RunState.running, RunState.paused):
        audit.record(session, actor=actor, action="abort_requested", entity=run)
    else:  # nothing is energised yet
        transition(session, run, RunState.aborted, error="aborted before it started",
                   actor=actor)
        run.finished_at = utcnow()
    return run


def request_pause(session: Session, run_id: int, *, actor: User) -> Run:
    """Pause a running run at the station's next batch: coils safe, the repetition redone."""
    run = get_run(session, run_id)
    if run.state != RunState.running:
        raise Conflict(f"run {run_id} is {run.state}; only a running run can be paused")
    if run.pause_requested_at is None:
        run.pause_requested_at = utcnow()
        audit.record(session, actor=actor, action="pause_requested", entity=run)
    return run


def request_resume(session: Session, run_id: int, *, actor: User) -> Run:
    """Resume a paused run (or withdraw a pause request not yet carried out)."""
    run = get_run(session, run_id)
    if run.pause_requested_at is None or run.state not in (RunState.running, RunState.paused):
        raise Conflict(f"run {run_id} is {run.state} and not paused; nothing to resume")
    run.pause_requested_at = None
    audit.record(session, actor=actor, action="resume_requested", entity=run)
    return run


def events_after(session: Session, run_id: int, *, after_id: int = 0) -> list[RunEvent]:
    get_run(session, run_id)
    query = (select(RunEvent).where(RunEvent.run_id == run_id, RunEvent.id > after_id)
             .order_by(RunEvent.id))
    return list(session.scalars(query))


def runs_query():
    return (
        select(Run)
        .options(selectinload(Run.axis), selectinload(Run.operator), selectinload(Run.result))
        .order_by(Run.id.desc())
    )


def get_run(session: Session, run_id: int) -> Run:
    run = session.get(Run, run_id)
    if run is None:
        raise NotFound(f"run {run_id} does not exist")
    return run


def samples_after(
    session: Session, run_id: int, *, after_id: int, limit: int, channels: list[str] | None = None
) -> list[Sample]:
    get_run(session, run_id)
    query = (
        select(Sample)
        .where(Sample.run_id == run_id, Sample.id > after_id)
        .where(Sample.channel.in_(channels) if channels else True)
        .order_by(Sample.id)
        .limit(min(limit, MAX_SAMPLE_PAGE))
    )
    return list(session.scalars(query))
