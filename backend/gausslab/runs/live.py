"""The live view of a run: one Server-Sent Events stream with its state, new samples and
acquisition events, until the run settles.

Events (each ``data`` is JSON):

- ``run`` — :class:`RunLive` whenever it changes (state, progress, step, ETA);
- ``samples`` — a :class:`SamplePage` of the samples recorded since the last one;
- ``event`` — a :class:`RunEventRead` (interlock, pause, resume, lost worker).

Every message carries ``id: <last sample id>:<last event id>``; a client that reconnects
sends it back as ``Last-Event-ID`` (or ``?after=``) and the stream continues from there,
so nothing is missed or sent twice.
"""

import asyncio
import time
from collections.abc import AsyncIterator
from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import BaseModel, Field
from sqlalchemy import select

from gausslab.db import session_factory
from gausslab.deps import CurrentUser, SessionDep
from gausslab.errors import Invalid
from gausslab.runs import service
from gausslab.runs.models import Run, RunState, RunStep
from gausslab.runs.schemas import RunEventRead, RunStepRead, SamplePage, SampleRead

router = APIRouter(prefix="/runs", tags=["runs"])

POLL_S = 0.5
#: states in which nothing more happens without a person acting: the stream ends
SETTLED = {RunState.solved, RunState.submitted, RunState.approved, RunState.aborted,
           RunState.failed, RunState.draft}


class RunLive(BaseModel):
    id: int
    state: RunState
    progress: float
    checkpoint: int = Field(description="repetitions completed")
    repetitions: int
    step: RunStepRead | None = Field(description="the step being recorded, or the last one")
    remaining_station_s: float = Field(description="station time the plan still needs")
    eta_s: float | None = Field(
        description="wall seconds to the end, from the progress rate this stream observed"
    )
    pause_requested_at: datetime | None
    abort_requested_at: datetime | None
    heartbeat_at: datetime | None
    error: str | None


def stream_cursor(
    after: Annotated[str | None, Query(description="resume after '<sample id>:<event id>'")]
    = None,
    last_event_id: Annotated[str | None, Header()] = None,
) -> tuple[int, int]:
    """Where the stream starts (checked before it starts: a bad cursor is a 422)."""
    cursor = last_event_id or after
    if not cursor:
        return 0, 0
    try:
        sample_id, event_id = (int(part) for part in cursor.split(":"))
    except ValueError:
        raise Invalid(f"after: {cursor!r} is not '<sample id>:<event id>'") from None
    return sample_id, event_id


def existing_run(session: SessionDep, run_id: int) -> int:
    return service.get_run(session, run_id).id  # 404 before the stream starts


class _Observer:
    """Reads what changed since the last look; each call in a session of its own."""

    def __init__(self, run_id: int, after_sample: int, after_event: int) -> None:
        self.run_id, self.after_sample, self.after_event = run_id, after_sample, after_event
        self._first: tuple[float, float] | None = None  # (monotonic, progress)
        self._planned: int | None = None  # steps in the run's plan

    def look(self) -> tuple[RunLive, SamplePage | None, list[RunEventRead]]:
        with session_factory()() as session:
            run = session.get(Run, self.run_id)
            step = session.scalars(
                select(RunStep).where(RunStep.run_id == run.id)
                .order_by(RunStep.index.desc()).limit(1)
            ).first()
            samples = service.samples_after(session, run.id, after_id=self.after_sample,
                                            limit=service.MAX_SAMPLE_PAGE)
            events = service.events_after(session, run.id, after_id=self.after_event)
            if self._planned is None:
                self._planned = len(service.plan_of(run))
            live = self._summary(run, step)
        page = None
        if samples:
            page = SamplePage(items=[SampleRead.model_validate(s) for s in samples],
                              next_after_id=samples[-1].id)
            self.after_sample = samples[-1].id
        if events:
            self.after_event = events[-1].id
        return live, page, [RunEventRead.model_validate(e) for e in events]

    def _summary(self, run: Run, step: RunStep | None) -> RunLive:
        p = run.parameters
        repetitions = int(p.get("repetitions", 0))
        remaining = max(0.0, (1.0 - run.progress) * self._planned * float(p.get("dwell_s", 0.0)))
        now = time.monotonic()
        eta = None
        if run.state == RunState.running:
            if self._first is None:
                self._first = (now, run.progress)
            elif run.progress > self._first[1]:
                rate = (run.progress - self._first[1]) / (now - self._first[0])
                eta = (1.0 - run.progress) / rate
        return RunLive(
            id=run.id, state=run.state, progress=run.progress, checkpoint=run.checkpoint,
            repetitions=repetitions,
            step=RunStepRead.model_validate(step) if step is not None else None,
            remaining_station_s=remaining, eta_s=eta,
            pause_requested_at=run.pause_requested_at,
            abort_requested_at=run.abort_requested_at, heartbeat_at=run.heartbeat_at,
            error=run.error,
        )

    @property
    def cursor(self) -> str:
        return f"{self.after_sample}:{self.after_event}"


#: the message bodies of the stream, declared in the OpenAPI schema for generated clients
MESSAGE_MODELS = (RunLive, SamplePage, RunEventRead)


@router.get("/{run_id}/live", response_class=EventSourceResponse,
            responses={200: {"description": "``run``, ``samples`` and ``event`` messages"}})
async def live_run(
    request: Request,
    session: SessionDep,
    _: CurrentUser,
    run_id: Annotated[int, Depends(existing_run)],
    cursor: Annotated[tuple[int, int], Depends(stream_cursor)],
) -> AsyncIterator[ServerSentEvent]:
    """Stream the run as it is recorded; the stream ends once the run has settled."""
    # The request's session (auth, the checks) would stay open for the whole stream:
    # give its connection back now; each look below uses a short session of its own.
    session.close()
    after_sample, after_event = cursor
    observer = _Observer(run_id, after_sample, after_event)
    last: RunLive | None = None
    while not await request.is_disconnected():
        live, page, events = await run_in_threadpool(observer.look)
        if page is not None:
            yield ServerSentEvent(event="samples", data=page, id=observer.cursor)
        for event in events:
            yield ServerSentEvent(event="event", data=event, id=observer.cursor)
        if live != last:
            yield ServerSentEvent(event="run", data=live, id=observer.cursor)
            last = live
        if live.state in SETTLED and page is None:
            return
        await asyncio.sleep(POLL_S)
