"""Runs: creation with validation before anything is energised, queries, time records."""

from datetime import date
from typing import Any

from pydantic import TypeAdapter
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from gausslab.audit import service as audit
from gausslab.auth.models import User
from gausslab.db import utcnow
from gausslab.errors import Conflict, Invalid, NotFound
from gausslab.lab import service as lab
from gausslab.lab.models import CoilAxis, CoilSystem, Instrument
from gausslab.lab.schemas import utc_today
from gausslab.runs import plans
from gausslab.runs.models import Run, RunEvent, RunState, Sample
from gausslab.runs.plans import PlannedStep
from gausslab.runs.schemas import (
    CoilConstantRunCreate,
    MagnetometerRunCreate,
    OrthogonalityRunCreate,
    RunCreate,
)

AXES = ("X", "Y", "Z")

MAX_SAMPLE_PAGE = 20_000
#: problems listed in one 422 (a plan with many bad steps repeats itself)
MAX_PROBLEMS = 5


def _axis(coil_system: CoilSystem, name: str, field: str) -> CoilAxis:
    axis = coil_system.axis(name)
    if axis is None:
        names = ", ".join(a.name for a in coil_system.axes)
        raise Invalid(f"{field}: coil system {coil_system.name!r} has no axis {name!r} ({names})")
    return axis


def draft_plan(coil_system: CoilSystem, data: RunCreate) -> tuple[list[str], list[PlannedStep]]:
    """The axes the run drives and its plan, from the procedure's template."""
    if isinstance(data, CoilConstantRunCreate):
        axis = _axis(coil_system, data.axis, "axis")
        if data.current_a > axis.max_current_a:  # the message the form shows at the field
            raise Invalid(
                f"current_a: {data.current_a} A is above the maximum current of axis "
                f"{axis.name} ({axis.max_current_a} A)"
            )
        return [axis.name], plans.coil_constant(axis=axis.name, current_a=data.current_a,
                                                repetitions=data.repetitions)
    if isinstance(data, OrthogonalityRunCreate):
        axes = [_axis(coil_system, name, "axes").name for name in data.axes]
        combinations = data.combinations_a or plans.polarity_combinations(data.current_a)
        return axes, plans.orthogonality(axes=tuple(axes), combinations_a=combinations,
                                         repetitions=data.repetitions)
    axes = [_axis(coil_system, name, "coil system").name for name in AXES]
    if isinstance(data, MagnetometerRunCreate):
        constants = {a.name: a.approx_constant_nt_per_a for a in coil_system.axes}
        return axes, plans.magnetometer(constants_nt_per_a=constants, field_ut=data.field_ut,
                                        repetitions=data.repetitions)
    return axes, plans.ambient_survey(axes=axes, repetitions=data.repetitions)


def site_ambient(coil_system: CoilSystem) -> dict[str, Any]:
    """The range check's ambient field from the site's newest survey values: the vector
    when magnitude, inclination and declination are known, else the magnitude alone (in
    the worst direction), else nothing (the check assumes 50 µT)."""
    ambient = coil_system.site.ambient if coil_system.site is not None else None
    if not ambient or ambient["magnitude_nt"] is None:
        return {}
    if ambient["inclination_deg"] is None or ambient["declination_deg"] is None:
        return {"ambient_nt": ambient["magnitude_nt"]}
    return {"ambient_vector": plans.ambient_vector_nt(
        magnitude_nt=ambient["magnitude_nt"], inclination_deg=ambient["inclination_deg"],
        declination_deg=ambient["declination_deg"])}


_RUN_CREATE = TypeAdapter(RunCreate)


def plan_of(run: Run) -> list[PlannedStep]:
    """The plan a stored run was created with (drafted again from its parameters)."""
    data = _RUN_CREATE.validate_python(
        {**run.parameters, "procedure": run.procedure, "coil_system_id": run.coil_system_id}
    )
    return draft_plan(run.coil_system, data)[1]


def create_run(session: Session, data: RunCreate, *, operator: User, station: str) -> Run:
    """Draft the run's plan, validate it before anything is energised, and queue it."""
    coil_system = session.get(CoilSystem, data.coil_system_id)
    if coil_system is None:
        raise Invalid(f"coil_system_id: coil system {data.coil_system_id} does not exist")
    instruments = _instruments_in_calibration(session, data.instrument_ids)
    axes, plan = draft_plan(coil_system, data)
    limits = {a.name: plans.AxisLimits(a.name, a.approx_constant_nt_per_a, a.max_current_a,
                                       a.resistance_ohm, a.max_power_w,
                                       plans.axis_direction(a.name, a.orientation))
              for a in coil_system.axes}
    if problems := plans.validate(plan, limits, **site_ambient(coil_system)):
        more = len(problems) - MAX_PROBLEMS
        raise Invalid("the sequence cannot run: " + "; ".join(problems[:MAX_PROBLEMS])
                      + (f"; and {more} more" if more > 0 else ""))
    run = Run(
        procedure=data.procedure,
        state=RunState.queued,
        coil_system=coil_system,
        axis=coil_system.axis(axes[0]) if len(axes) == 1 else None,
        operator=operator,
        station=station,
        parameters={**data.model_dump(mode="json", exclude={"procedure", "coil_system_id",
                                                            "instrument_ids"}),
                    "axes": axes},
        instruments=instruments,
    )
    session.add(run)
    session.flush()
    in_force = lab.record_certificates_in_force(session, run, on=utc_today())
    audit.record(session, actor=operator, action="create", entity=run,
                 changes={"procedure": run.procedure, "coil_system_id": coil_system.id,
                          **run.parameters, "instrument_ids": [i.id for i in instruments],
                          "certificate_ids": in_force})
    return run


def _instruments_in_calibration(session: Session, ids: list[int]) -> list[Instrument]:
    """The instruments named, each active and in calibration today (UTC); else a 422 naming
    every one that is not and why."""
    ids = list(dict.fromkeys(ids))
    found = {i.id: i for i in session.scalars(select(Instrument).where(Instrument.id.in_(ids)))}
    today = utc_today()
    problems = [f"instrument {i} does not exist" if i not in found
                else lab.calibration_problem(found[i], on=today) for i in ids]
    if problems := [p for p in problems if p]:
        raise Invalid("instrument_ids: " + "; ".join(problems))
    return sorted(found.values(), key=lambda i: i.id)  # as Run.instruments loads them


def instruments_calibrated_during(session: Session, ids: list[int], *, first: date,
                                  last: date) -> list[Instrument]:
    """The instruments of a record measured from ``first`` to ``last`` (an import): each
    needs a calibration certificate in force then — calibrated on or before ``first`` and
    due no earlier than ``last``; else a 422 naming every one that had none."""
    ids = list(dict.fromkeys(ids))
    found = {i.id: i for i in session.scalars(select(Instrument).where(Instrument.id.in_(ids)))}
    problems = []
    for i in ids:
        if i not in found:
            problems.append(f"instrument {i} does not exist")
            continue
        in_force = [c for c in found[i].certificates if c.calibration_date <= first]
        if not in_force:
            problems.append(f"{found[i].label} has no calibration certificate from before "
                            f"the record ({first})")
        elif in_force[0].due_date < last:  # newest first
            problems.append(f"{found[i].label} was due for calibration on "
                            f"{in_force[0].due_date}, before the record ended ({last})")
    if problems:
        raise Invalid("instrument_ids: " + "; ".join(problems))
    return sorted(found.values(), key=lambda i: i.id)


def transition(session: Session, run: Run, state: RunState, *, error: str | None = None,
               actor: User | None = None) -> None:
    """Move a run to ``state`` (audited); ``error`` says why a run failed."""
    before = audit.snapshot(run, "state", "error")
    run.state = state
    if error is not None:
        run.error = error
    audit.record_update(session, actor=actor, action="state", entity=run, before=before)


ABORTABLE_STATES = {RunState.draft, RunState.queued, RunState.running, RunState.paused}


def request_abort(session: Session, run_id: int, *, actor: User) -> Run:
    """Stop a run: a queued one at once, a running one at the station's next reading."""
    run = get_run(session, run_id)
    if run.state not in ABORTABLE_STATES:
        raise Conflict(
            f"run {run_id} is {run.state}; only a queued, running or paused run can be aborted"
        )
    before = audit.snapshot(run, "abort_requested_at")
    run.abort_requested_at = run.abort_requested_at or utcnow()
    if run.state in (RunState.running, RunState.paused):
        audit.record_update(session, actor=actor, action="abort_requested", entity=run,
                            before=before)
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
        before = audit.snapshot(run, "pause_requested_at")
        run.pause_requested_at = utcnow()
        audit.record_update(session, actor=actor, action="pause_requested", entity=run,
                            before=before)
    return run


def request_resume(session: Session, run_id: int, *, actor: User) -> Run:
    """Resume a paused run (or withdraw a pause request not yet carried out)."""
    run = get_run(session, run_id)
    if run.pause_requested_at is None or run.state not in (RunState.running, RunState.paused):
        raise Conflict(f"run {run_id} is {run.state} and not paused; nothing to resume")
    before = audit.snapshot(run, "pause_requested_at")
    run.pause_requested_at = None
    audit.record_update(session, actor=actor, action="resume_requested", entity=run,
                        before=before)
    return run


def events_after(session: Session, run_id: int, *, after_id: int = 0) -> list[RunEvent]:
    get_run(session, run_id)
    query = (select(RunEvent).where(RunEvent.run_id == run_id, RunEvent.id > after_id)
             .order_by(RunEvent.id))
    return list(session.scalars(query))


def runs_query():
    return (
        select(Run)
        .options(selectinload(Run.axis), selectinload(Run.operator), selectinload(Run.result),
                 selectinload(Run.instruments), selectinload(Run.certificates_in_force))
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
