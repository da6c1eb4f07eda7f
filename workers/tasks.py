"""Thin Celery tasks: take ids, re-fetch, call the services; each is idempotent."""

from celery.signals import worker_ready

import gausslab.models  # noqa: F401 (every mapper, before the first query)
from gausslab.db import session_factory
from gausslab.hardware.station import Station
from gausslab.runs import acquisition, solving
from gausslab.runs.models import RunState
from gausslab.settings import get_settings
from workers import dispatch
from workers.celery_app import app, station_queue


def _open_station() -> Station:
    return Station.from_descriptor(get_settings().station_file)


@worker_ready.connect
def recover_station(sender, **_) -> None:
    """A station worker starts by making its station safe and failing orphaned runs."""
    name = get_settings().station_name
    if station_queue(name) in (sender.app.amqp.queues.consume_from or {}):
        acquisition.recover_station(session_factory(), name, _open_station)


@app.task(name="gausslab.acquire_run")
def acquire_run(run_id: int) -> str:
    state = acquisition.acquire(session_factory(), run_id, _open_station)
    if state == RunState.acquired:
        dispatch.solve(run_id)
    return state


@app.task(name="gausslab.solve_run")
def solve_run(run_id: int) -> str:
    return solving.solve(session_factory(), run_id)
