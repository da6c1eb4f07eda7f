"""The Celery application: broker from settings, routes in one place, JSON only."""

from celery import Celery

from gausslab.settings import get_settings

SOLVE_QUEUE = "solve"
REPORTS_QUEUE = "reports"


def station_queue(station: str) -> str:
    """Hardware tasks run on the PC wired to the instruments: one queue per station."""
    return f"station.{station}"


def _transport_options(broker_url: str) -> dict:
    if broker_url.startswith("filesystem://"):
        # The embedded demo's broker: a folder, no server.
        folder = get_settings().data_dir / "broker"
        for sub in ("processed", "control"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        return {
            "data_folder_in": str(folder),
            "data_folder_out": str(folder),
            "processed_folder": str(folder / "processed"),
            "control_folder": str(folder / "control"),
            "store_processed": False,
        }
    return {"visibility_timeout": 4 * 3600}  # longer than the longest acquisition


def create_celery() -> Celery:
    broker_url = get_settings().broker_url
    app = Celery("gausslab", broker=broker_url, include=["workers.tasks"])
    app.conf.update(
        broker_transport_options=_transport_options(broker_url),
        broker_connection_retry_on_startup=True,
        task_serializer="json",
        accept_content=["json"],
        task_ignore_result=True,  # run state lives in the database
        task_acks_late=True,
        worker_prefetch_multiplier=1,
        task_default_queue=SOLVE_QUEUE,
        task_routes={
            "gausslab.solve_run": {"queue": SOLVE_QUEUE},
            "gausslab.issue_certificate": {"queue": REPORTS_QUEUE},
            # gausslab.acquire_run is routed per call to its station's queue.
        },
        timezone="UTC",
        enable_utc=True,
    )
    return app


app = create_celery()
