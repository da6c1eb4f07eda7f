"""Test fixtures on real components: a fresh PostgreSQL database per session, real Redis,
a real Celery worker process, the virtual lab on real ptys, uvicorn for the browser."""

import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers import bearer, make_user

RUN_ID = secrets.token_hex(4)
VAR = Path(tempfile.mkdtemp(prefix=f"gausslab-test-{RUN_ID}-"))
PG_SERVER = os.environ.get("GAUSSLAB_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432")
DB_NAME = f"gausslab_test_{RUN_ID}"
REDIS_URL = os.environ.get("GAUSSLAB_TEST_REDIS", "redis://127.0.0.1:6379")

# Settings are read from the environment once per process: set them before any import.
os.environ.update(
    GAUSSLAB_MODE="test",
    GAUSSLAB_DATABASE_URL=f"{PG_SERVER}/{DB_NAME}",
    # A Redis database of its own and a station queue of its own: runs do not mix.
    GAUSSLAB_BROKER_URL=f"{REDIS_URL}/{1 + int(RUN_ID, 16) % 15}",
    GAUSSLAB_STATION_NAME=f"test-{RUN_ID}",
    GAUSSLAB_STATION_FILE=str(VAR / "station.json"),
    GAUSSLAB_SECRET_KEY=secrets.token_urlsafe(32),
)


def _admin_engine():
    from sqlalchemy import create_engine

    return create_engine(f"{PG_SERVER}/postgres", isolation_level="AUTOCOMMIT")


@pytest.fixture(scope="session")
def database() -> Iterator[str]:
    """A new PostgreSQL database migrated by Alembic; dropped at the end of the session."""
    from sqlalchemy import text

    from gausslab.migrate import upgrade

    admin = _admin_engine()
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{DB_NAME}"'))
    url = os.environ["GAUSSLAB_DATABASE_URL"]
    upgrade(url)
    yield url
    from gausslab.db import get_engine

    get_engine().dispose()
    with admin.connect() as conn:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{DB_NAME}" WITH (FORCE)'))
    admin.dispose()


@pytest.fixture
def db_session(database):
    from gausslab.db import session_factory

    with session_factory()() as session:
        yield session


@pytest.fixture(scope="session")
def client(database):
    from fastapi.testclient import TestClient

    from gausslab.app import create_app

    with TestClient(create_app()) as test_client:
        yield test_client


@pytest.fixture(scope="session")
def auth_headers(client) -> dict[str, str]:
    """Bearer headers of a technician."""
    return bearer(client, *make_user("technician"))


@pytest.fixture(scope="session")
def demo_data(database) -> None:
    from gausslab.db import session_scope
    from gausslab.seed import seed_demo

    with session_scope() as session:
        seed_demo(session)


@pytest.fixture(scope="session")
def demo_credentials(demo_data) -> tuple[str, str]:
    from gausslab.seed import DEMO_EMAIL, DEMO_PASSWORD

    return DEMO_EMAIL, DEMO_PASSWORD


@pytest.fixture(scope="session")
def redis_broker() -> str:
    """The real Redis broker, emptied of any earlier run's messages."""
    import redis

    url = os.environ["GAUSSLAB_BROKER_URL"]
    connection = redis.Redis.from_url(url)
    try:
        connection.ping()
    except redis.ConnectionError as exc:
        pytest.fail(f"Redis is not reachable at {url}: {exc}")
    connection.flushdb()
    return url


@pytest.fixture(scope="session")
def virtual_lab():
    """The emulated instruments on real ptys, in this process; descriptor on disk."""
    from gausslab.sim.lab import VirtualLab

    with VirtualLab(seed=7, acceleration=200.0) as lab:
        lab.write_descriptor(os.environ["GAUSSLAB_STATION_FILE"])
        yield lab


class Process:
    """A child process whose output is kept for the failure message."""

    def __init__(self, command: list[str], ready: str, timeout: float = 60.0,
                 env: dict[str, str] | None = None):
        self.output: list[str] = []
        self.popen = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=os.environ.copy() if env is None else env,
            start_new_session=True,  # its own process group: stopping it stops its children
        )
        seen = threading.Event()

        def pump():
            for line in self.popen.stdout:
                self.output.append(line)
                if ready in line:
                    seen.set()

        threading.Thread(target=pump, daemon=True).start()
        deadline = time.monotonic() + timeout
        while not seen.wait(0.2):
            if self.popen.poll() is not None or time.monotonic() > deadline:
                self.stop()
                pytest.fail(f"{command[:6]} did not start:\n{''.join(self.output[-40:])}")

    def signal(self, signum: int) -> None:
        try:
            os.killpg(self.popen.pid, signum)
        except ProcessLookupError:
            pass

    def stop(self) -> None:
        self.signal(signal.SIGTERM)
        try:
            self.popen.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.popen.wait()


@pytest.fixture(scope="session")
def celery_worker(database, redis_broker, virtual_lab) -> Iterator[list[Process]]:
    """Real Celery worker processes: this run's station queue, and solve + reports."""
    from gausslab.cli import compute_queues, station_queue, worker_command

    _abort_runs_left_queued()
    workers = [Process(worker_command(station_queue(), concurrency=1), ready="ready."),
               Process(worker_command(compute_queues(), concurrency=2), ready="ready.")]
    yield workers
    for worker in workers:
        worker.stop()


def _abort_runs_left_queued() -> None:
    """Runs that tests without a station queued (to check creation rules) would otherwise
    all be acquired, and solved, before the first test that waits for its own run."""
    from sqlalchemy import select

    from gausslab.db import session_scope
    from gausslab.runs.models import Run, RunState
    from gausslab.runs.service import transition

    with session_scope() as session:
        for run in session.scalars(select(Run).where(Run.state == RunState.queued)):
            transition(session, run, RunState.aborted,
                       error="left queued by a test that needed no station")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def live_server(celery_worker, demo_data) -> Iterator[str]:
    """uvicorn serving the API and the built frontend, on a free port."""
    from gausslab.settings import get_settings

    if not (get_settings().frontend_dist / "index.html").is_file():
        pytest.fail("frontend/dist is missing: build the frontend (npm run build) first")
    port = free_port()
    server = Process(
        [sys.executable, "-m", "uvicorn", "gausslab.app:app", "--host", "127.0.0.1",
         "--port", str(port)],
        ready="Uvicorn running on",  # the socket is bound (startup completes before that)
    )
    yield f"http://127.0.0.1:{port}"
    server.stop()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing test that used the worker processes shows their last log lines."""
    report = yield
    if report.failed and call.when == "call" and "celery_worker" in item.fixturenames:
        for worker in item.funcargs.get("celery_worker", []):
            label = " ".join(worker.popen.args[5:8])  # worker --queues <queues>
            report.sections.append((label, "".join(worker.output[-60:])))
    return report
