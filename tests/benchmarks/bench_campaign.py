"""Benchmark: a 50-repetition, three-axis coil-constant campaign on the virtual lab, end to
end — API → Redis → station worker → virtual lab on ptys → PostgreSQL → solve worker.

The baseline, in the same run, is the station time the plan needs divided by the lab's
acceleration: what a perfect system would take. The ratio is the software's overhead.

    .venv/bin/python -m tests.benchmarks.bench_campaign [--acceleration 200 1000]

Needs the PostgreSQL and Redis servers of the tests; makes and drops a database of its own.
"""

import argparse
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TAG = secrets.token_hex(4)
DB = f"gausslab_bench_{TAG}"
SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432"
VAR = Path(tempfile.mkdtemp(prefix=f"gausslab-bench-{TAG}-"))
os.environ.update(
    GAUSSLAB_MODE="test", GAUSSLAB_DATABASE_URL=f"{SERVER}/{DB}",
    GAUSSLAB_BROKER_URL=f"redis://127.0.0.1:6379/{1 + int(TAG, 16) % 15}",
    GAUSSLAB_STATION_NAME=f"bench-{TAG}", GAUSSLAB_STATION_FILE=str(VAR / "station.json"),
    GAUSSLAB_DATA_DIR=str(VAR),
)

from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from gausslab.cli import compute_queues, station_queue, worker_command

AXES = {"X": 0.95, "Y": 0.9, "Z": 0.6}  # currents that keep the field in the GSM-19's range
REPETITIONS, DWELL_S = 50, 20.0
STEPS = 3 * REPETITIONS + 1


def start(command: list[str], ready: str) -> subprocess.Popen:
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True)
    for line in process.stdout:
        if ready in line:
            return process
    raise RuntimeError(f"{command[:4]} did not start")


def stop(process: subprocess.Popen) -> None:
    os.killpg(process.pid, signal.SIGTERM)
    process.wait(timeout=30)


def campaign(client: TestClient, headers: dict, system_id: int) -> float:
    t0 = time.perf_counter()
    ids = []
    for axis, current in AXES.items():
        response = client.post("/api/v1/runs", headers=headers, json={
            "coil_system_id": system_id, "axis": axis, "current_a": current,
            "repetitions": REPETITIONS, "dwell_s": DWELL_S})
        assert response.status_code == 201, response.text
        ids.append(response.json()["id"])
    while True:
        runs = [client.get(f"/api/v1/runs/{i}", headers=headers).json() for i in ids]
        if all(r["state"] in ("solved", "failed", "aborted") for r in runs):
            break
        time.sleep(0.2)
    wall = time.perf_counter() - t0
    for r in runs:
        assert r["state"] == "solved", r["error"]
        print(f"  axis {r['axis_name']}: {r['result']['value']:.2f} nT/A, "
              f"n = {r['result']['details']['n']}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--acceleration", type=float, nargs="+", default=[200.0])
    args = parser.parse_args()
    admin = create_engine(f"{SERVER}/postgres", isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f'CREATE DATABASE "{DB}"'))
    processes = []
    try:
        subprocess.run([sys.executable, "-m", "gausslab.cli", "migrate"], check=True)
        subprocess.run([sys.executable, "-m", "gausslab.cli", "seed"], check=True,
                       stdout=subprocess.DEVNULL)
        from gausslab.app import app

        client = TestClient(app)
        token = client.post("/api/v1/auth/token", data={
            "username": "demo@gausslab.example", "password": "gausslab-demo"}).json()
        headers = {"Authorization": f"Bearer {token['access_token']}"}
        system = next(s for s in client.get("/api/v1/coil-systems", headers=headers)
                      .json()["items"] if "virtual lab" in s["name"])
        processes.append(start(worker_command(compute_queues(), 2), "ready."))
        print(f"{STEPS} steps x {DWELL_S:g} s x {len(AXES)} axes = "
              f"{STEPS * DWELL_S * len(AXES):.0f} s of station time, on {os.cpu_count()} cores")
        for acceleration in args.acceleration:
            lab = start([sys.executable, "-m", "gausslab.sim.lab", "--descriptor",
                         os.environ["GAUSSLAB_STATION_FILE"], "--acceleration",
                         str(acceleration)], "station.json")
            station = start(worker_command(station_queue(), 1), "ready.")
            try:
                wall = campaign(client, headers, system["id"])
            finally:
                stop(station)
                stop(lab)
            ideal = STEPS * DWELL_S * len(AXES) / acceleration
            print(f"acceleration {acceleration:g}x: campaign {wall:.1f} s wall; ideal "
                  f"{ideal:.1f} s; ratio {wall / ideal:.3f}")
    finally:
        for process in processes:
            stop(process)
        from gausslab.db import get_engine

        get_engine().dispose()
        with admin.connect() as c:
            c.execute(text(f'DROP DATABASE "{DB}" WITH (FORCE)'))


if __name__ == "__main__":
    main()
