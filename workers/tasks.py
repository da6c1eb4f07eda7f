"""Thin Celery tasks: take ids, re-fetch, call the services; each is idempotent."""

import gausslab.models  # noqa: F401 (every mapper, before the first query)
from gausslab.db import session_factory
from gausslab.hardware.station import Station
from gausslab.runs import acquisition, solving
from gausslab.runs.models import RunState
from gausslab.settings import get_settings
from workers import dispatch
from workers.celery_app import app


@app.task(name="gausslab.acquire_run")
def acquire_run(run_id: int) -> str:
    station_file = get_settings().station_file
    state = acquisition.acquire(
        session_factory(), run_id, lambda: Station.from_descriptor(station_file)
    )
    if state == RunState.acquired:
        dispatch.solve(run_id)
    return state


@app.task(name="gausslab.solve_run")
def solve_run(run_id: int) -> str:
    return solving.solve(session_factory(), run_id)
