from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, File, Form, Query, UploadFile, status
from fastapi.responses import StreamingResponse

from gausslab.deps import CurrentUser, Operator, SessionDep
from gausslab.errors import Invalid
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs import records, service
from gausslab.runs.schemas import (
    RecordImportForm,
    RecordRead,
    RunCreate,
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
def start_run(session: SessionDep, user: Operator, data: RunCreate) -> RunRead:
    """Draft the procedure's sequence, validate it, and queue the run on the station's
    worker. ``procedure`` chooses the body; without it, a coil constant."""
    run = service.create_run(
        session, data, operator=user, station=get_settings().station_name
    )
    session.commit()  # the worker must find the run: enqueue only after commit
    dispatch.acquire(run.id, station=run.station)
    return RunRead.model_validate(run)


@router.post("/import", status_code=status.HTTP_201_CREATED)
def import_run(
    session: SessionDep,
    user: Operator,
    files: Annotated[list[UploadFile], File(
        description="time records: CSV (time + channel columns) or IAGA-2002; separate "
        "instrument logs are merged by timestamp onto the magnetometer's")],
    data: Annotated[RecordImportForm, Form()],
) -> RunRead:
    """Import a recorded coil-constant sequence (zero, +I, −I steps): the logs are merged
    by timestamp onto the magnetometer's, the steps are found in the measured current, the
    run is stored as acquired and its solve is queued.

    Files: **CSV** with a header line: ``time`` (ISO 8601 with a UTC offset, e.g.
    ``2026-12-13T10:00:00.25Z``) and channel columns ``field_nt``, ``current_a``,
    ``voltage_v`` (with ``shunt_ohm``), ``quality``, ``x_nt`` … (an empty cell is a missing
    reading; a ``step`` column is ignored), or **IAGA-2002** (F → ``field_nt``;
    99999/88888 are missing). A bad file is a 422 naming the file and line."""
    uploads = [(f.filename or f"file {i + 1}", f.file.read()) for i, f in enumerate(files)]
    run = records.import_coil_constant_run(session, uploads, data, operator=user)
    session.commit()  # the solve worker must find the run: enqueue only after commit
    dispatch.solve(run.id)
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


@router.get("/{run_id}/record")
def get_record(
    session: SessionDep,
    _: CurrentUser,
    run_id: int,
    channel: Annotated[list[str] | None, Query(description="only these channels")] = None,
    start: Annotated[datetime | None, Query(description="from this time (UTC offset required)")]
    = None,
    end: Annotated[datetime | None, Query(description="to this time (UTC offset required)")]
    = None,
    max_points: Annotated[int, Query(ge=4, le=records.MAX_POINTS_LIMIT)] = 5000,
) -> RecordRead:
    """The time record for plotting: at most ``max_points`` points per channel; a longer
    channel keeps the first, lowest, highest and last sample of each time bucket."""
    return RecordRead.model_validate(records.decimated_record(
        session, run_id, channels=channel, start=start, end=end, max_points=max_points))


@router.get(
    "/{run_id}/record.csv",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/csv": {}}, "description": "the whole time record"}},
)
def get_record_csv(session: SessionDep, _: CurrentUser, run_id: int) -> StreamingResponse:
    """The whole time record as CSV (time, one column per channel, step), streamed; it
    can be imported again."""
    service.get_run(session, run_id)  # 404 before the stream starts
    return StreamingResponse(
        records.stream_record_csv(run_id), media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-record.csv"'})


@router.get(
    "/{run_id}/record.iaga2002",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/plain": {}},
                     "description": "the magnetometer record in IAGA-2002"}},
)
def get_record_iaga2002(session: SessionDep, _: CurrentUser, run_id: int) -> StreamingResponse:
    """The magnetometer record (F; X, Y, Z when recorded) in the INTERMAGNET exchange
    format IAGA-2002, streamed; it can be imported again."""
    run = service.get_run(session, run_id)  # 404 before the stream starts
    if "field_nt" not in records.run_channels(session, run_id):
        raise Invalid(f"run {run_id} has no magnetometer record (field_nt) to export")
    return StreamingResponse(
        records.stream_record_iaga2002(run_id, station=run.station),
        media_type="text/plain; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.sec"'})
