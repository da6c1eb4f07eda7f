"""Enqueue work; called by services after their transaction has committed."""

from workers.celery_app import app, station_queue


def acquire(run_id: int, *, station: str) -> None:
    app.send_task("gausslab.acquire_run", args=[run_id], queue=station_queue(station))


def solve(run_id: int) -> None:
    app.send_task("gausslab.solve_run", args=[run_id])
