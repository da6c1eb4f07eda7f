"""The embedded default (`gausslab demo`): SQLite, a folder broker, worker subprocesses and
the virtual lab, started as a new user would, and used for one run."""

import os
import sys
from datetime import UTC, datetime
from pathlib import Path

import httpx

from gausslab.seed import DEMO_EMAIL, DEMO_PASSWORD
from tests.conftest import Process, free_port
from tests.helpers import wait_for


def test_demo_runs_a_calibration(tmp_path):
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("GAUSSLAB_")}
    env["GAUSSLAB_DATA_DIR"] = str(tmp_path)
    demo = Process([sys.executable, "-m", "gausslab.cli", "demo", "--port", str(port)],
                   ready="Uvicorn running on", env=env)
    try:
        assert any(DEMO_EMAIL in line and DEMO_PASSWORD in line for line in demo.output)
        api = httpx.Client(base_url=f"http://127.0.0.1:{port}/api/v1", timeout=10)
        token = api.post("/auth/token", data={"username": DEMO_EMAIL, "password": DEMO_PASSWORD})
        api.headers["Authorization"] = f"Bearer {token.json()['access_token']}"
        system = api.get("/coil-systems").json()["items"][0]
        run = api.post("/runs", json={"coil_system_id": system["id"], "axis": "Y",
                                      "current_a": 0.9, "repetitions": 3, "dwell_s": 10}).json()

        def finished():
            state = api.get(f"/runs/{run['id']}").json()
            return state if state["state"] in {"solved", "failed"} else None

        done = wait_for(finished, timeout=90, what="the demo run")
        assert done["state"] == "solved", done["error"]
        assert abs(done["result"]["value"] - 48143.03) < 1.0
        # the virtual lab's accelerated clock starts in the past: no record from the future
        finished_at = datetime.fromisoformat(done["finished_at"])
        assert finished_at < datetime.now(UTC)
        assert (tmp_path / "demo.sqlite").is_file()
    finally:
        demo.stop()
    assert demo.popen.returncode is not None
    # and no worker of it outlives it (they run in process groups of their own)
    wait_for(lambda: not processes_with_data_dir(tmp_path), timeout=15,
             what="the demo's workers to stop")


def processes_with_data_dir(data_dir) -> list[int]:
    """The processes whose environment names ``data_dir`` as GAUSSLAB_DATA_DIR (Linux)."""
    wanted = f"GAUSSLAB_DATA_DIR={data_dir}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                environ = (entry / "environ").read_bytes().split(b"\0")
                state = (entry / "stat").read_text().split()[2]
            except OSError:  # gone meanwhile, or not ours to read
                continue
            if wanted in environ and state != "Z":
                found.append(int(entry.name))
    return found
