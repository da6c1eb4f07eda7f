from typing import Annotated

from fastapi import APIRouter, Query, status

from gausslab.deps import CurrentUser, Operator, SessionDep
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs import service
from gausslab.runs.schemas import (
    CoilConstantRunCreate,
    RunEventRead,
    RunRead,
    RunStepRead,
    SamplePage,
    SampleRead,
)
from gausslab.settings import get_settings
from workers import dispatch

router = APIRouter(prefix="/runs", tags=["runs"])


@router.post("", status_code=status.HTTP_201_CREATED)
def start_run(session: SessionDep, user: Operator, data: CoilConstantRunCreate) -> RunRead:
    """Validate and queue a run on the station's worker."""
    run = service.create_coil_constant_run(
        session, data, operator=user, station=get_settings().station_name
    )
    session.commit()  # the worker must find the run: enqueue only after commit
    dispatch.acquire(run.id, station=run.station)
    return RunRead.model_validate(run)


@router.post("/{run_id}/abort")
def abort_run(session: SessionDep, user: Operator, run_id: int) -> RunRead:
    """Abort a queued or running run; the coils are de-energised and the data kept."""
    return RunRead.model_validate(service.request_abort(session, run_id, actor=user))


@router.post("/{run_id}/pause")
def pause_run(session: SessionDep, user: Operator, run_id: int) -> RunRead:
    """Pause a running run: the coils are de-energised and the current repetition is
    recorded again on resume."""
    return RunRead.model_validate(service.request_pause(session, run_id, actor=user))


@router.post("/{run_id}/resume")
def resume_run(session: SessionDep, user: Operator, run_id: int) -> RunRead:
    """Resume a paused run from its last complete repetition."""
    return RunRead.model_validate(service.request_resume(session, run_id, actor=user))


@router.get("/{run_id}/steps")
def get_steps(session: SessionDep, _: CurrentUser, run_id: int) -> list[RunStepRead]:
    """The steps as carried out, repeated ones included (``abandoned``, with the reason)."""
    return [RunStepRead.model_validate(s) for s in service.get_run(session, run_id).steps]


@router.get("/{run_id}/events")
def get_events(
    session: SessionDep, _: CurrentUser, run_id: int,
    after_id: Annotated[int, Query(ge=0)] = 0,
) -> list[RunEventRead]:
    """What happened during acquisition: interlocks, pauses, resumes, lost workers."""
    return [RunEventRead.model_validate(e)
            for e in service.events_after(session, run_id, after_id=after_id)]


@router.get("")
def list_runs(session: SessionDep, _: CurrentUser, paging: Paging) -> Page[RunRead]:
    return paginate(session, service.runs_query(), paging, RunRead)


@router.get("/{run_id}")
def get_run(session: SessionDep, _: CurrentUser, run_id: int) -> RunRead:
    return RunRead.model_validate(service.get_run(session, run_id))


@router.get("/{run_id}/samples")
def get_samples(
    session: SessionDep,
    _: CurrentUser,
    run_id: int,
    after_id: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int, Query(ge=1, le=service.MAX_SAMPLE_PAGE)] = 5000,
    channel: Annotated[list[str] | None, Query(description="only these channels")] = None,
) -> SamplePage:
    """The time record in insertion order; poll with ``after_id`` for live updates."""
    samples = service.samples_after(
        session, run_id, after_id=after_id, limit=limit, channels=channel
    )
    return SamplePage(
        items=[SampleRead.model_validate(s) for s in samples],
        next_after_id=samples[-1].id if samples else after_id,
    )
