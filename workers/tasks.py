"""Thin Celery tasks: take ids, re-fetch, call the services; each is idempotent."""

import threading

from celery.signals import worker_process_init, worker_ready

import gausslab.models  # noqa: F401 (every mapper, before the first query)
from gausslab.db import get_engine, session_factory
from gausslab.hardware.station import Station
from gausslab.runs import acquisition, solving
from gausslab.runs.models import RunState
from gausslab.settings import get_settings
from workers import dispatch
from workers.celery_app import app, station_queue


def _open_station() -> Station:
    return Station.from_descriptor(get_settings().station_file)


@worker_process_init.connect
def fresh_connection_pool(**_) -> None:
    """A forked pool process must not share the parent's database connections."""
    get_engine().dispose(close=False)


@worker_ready.connect
def start_station_guard(sender, **_) -> None:
    """A station worker's main process guards its station for as long as it lives: at
    start and then every second, a run left running by a dead acquisition gets its coils
    de-energised and is queued again to resume from its checkpoint."""
    name = get_settings().station_name
    if station_queue(name) not in (sender.app.amqp.queues.consume_from or {}):
        return
    sessions = session_factory()
    # The guard holds the station lock while it checks, so no acquisition starts on coils
    # that a dead one left energised before they are made safe.
    for run_id in acquisition.guard_station(sessions, name, _open_station):
        dispatch.acquire(run_id, station=name)
    threading.Thread(
        target=acquisition.guard_forever,
        args=(sessions, name, _open_station, lambda run_id: dispatch.acquire(run_id, station=name)),
        name=f"station-guard-{name}", daemon=True,
    ).start()


@app.task(name="gausslab.acquire_run")
def acquire_run(run_id: int) -> str:
    state = acquisition.acquire(session_factory(), run_id, _open_station)
    if state == RunState.acquired:
        dispatch.solve(run_id)
    return state


@app.task(name="gausslab.solve_run")
def solve_run(run_id: int) -> str:
    return solving.solve(session_factory(), run_id)
