"""Benchmark: the worker's solve of a stored 50-repetition run, from PostgreSQL to result.

The library pipeline alone (bench_timerecords.py) is the baseline, measured in the same run,
so the ratio shows what loading the time record from the database costs.

    .venv/bin/python tests/benchmarks/bench_solve_run.py

Needs the PostgreSQL server of the tests (127.0.0.1:5432, trust auth); it makes and drops
a database of its own.
"""

import os
import secrets
import time
from datetime import UTC, datetime, timedelta

import numpy as np

DB = f"gausslab_bench_{secrets.token_hex(4)}"
SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432"
os.environ.update(GAUSSLAB_MODE="test", GAUSSLAB_DATABASE_URL=f"{SERVER}/{DB}")

from sqlalchemy import create_engine, insert, text

from gausslab.db import get_engine, session_factory
from gausslab.migrate import upgrade
from tests.benchmarks.bench_timerecords import DEAD_BAND_S, STEP_S, make_run, pipeline


def store(session, record) -> int:
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run, RunState, RunStep, Sample

    system = CoilSystem(name="bench", kind="helmholtz", axes=[CoilAxis(
        name="X", orientation="N-S", approx_constant_nt_per_a=78_788, resistance_ohm=1,
        max_current_a=1)])
    user = User(email="bench@lab.example", password_hash="-", role="technician")
    run = Run(procedure="coil_constant", state=RunState.acquired, coil_system=system,
              axis=system.axes[0], operator=user, station="bench",
              parameters={"dead_band_s": DEAD_BAND_S, "dwell_s": STEP_S})
    session.add(run)
    session.flush()
    t0 = datetime(2026, 12, 13, tzinfo=UTC)
    at = [t0 + timedelta(seconds=float(s)) for s in record["time_s"]]
    session.add_all(RunStep(run_id=run.id, index=i, repetition=i // 3,
                            commanded_current_a=float(level),
                            started_at=t0 + timedelta(seconds=float(start)),
                            ended_at=t0 + timedelta(seconds=float(end)))
                    for i, (level, start, end) in enumerate(zip(
                        record["levels"], record["step_start_s"], record["step_end_s"])))
    # Each sample names the step it was recorded in, as the acquisition writes it.
    step = np.searchsorted(record["step_start_s"], record["time_s"], side="right") - 1
    rows = [{"run_id": run.id, "time": t, "channel": channel, "value": float(v),
             "step": int(k)}
            for channel in ("field_nt", "current_a")
            for t, v, k in zip(at, record[channel], step)]
    session.execute(insert(Sample), rows)
    session.commit()
    return run.id


def best_of(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times))


def main() -> None:
    from gausslab.runs.models import Run
    from gausslab.runs.solving import solve_coil_constant

    admin = create_engine(f"{SERVER}/postgres", isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{DB}"'))
    try:
        upgrade()
        record = make_run()
        with session_factory()() as session:
            run_id = store(session, record)

            def solve_fresh():  # as the worker does: fetch the run, solve, nothing kept
                solve_coil_constant(session, session.get(Run, run_id))
                session.rollback()

            solve_fresh()  # warm-up
            stored = best_of(solve_fresh)
        library = best_of(lambda: pipeline(record))
        n = 2 * len(record["time_s"])
        print(f"run: {len(record['levels'])} steps, {n} samples in PostgreSQL")
        print(f"library only (baseline)     best {library[0] * 1e3:7.1f} ms  median "
              f"{library[1] * 1e3:7.1f} ms")
        print(f"worker solve from database  best {stored[0] * 1e3:7.1f} ms  median "
              f"{stored[1] * 1e3:7.1f} ms  ({stored[0] / library[0]:.0f}x the baseline; "
              "target 200 ms)")
    finally:
        get_engine().dispose()
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{DB}" WITH (FORCE)'))


if __name__ == "__main__":
    main()
