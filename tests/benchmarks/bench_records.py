"""Benchmark: time records at scale in PostgreSQL — ingestion and the decimated fetch.

    .venv/bin/python tests/benchmarks/bench_records.py

Needs the PostgreSQL server of the tests (127.0.0.1:5432, trust auth); it makes and drops
a database of its own.

1. Ingestion of readings (field_nt, current_a, quality per reading, as acquisition writes
   them) into ``samples``: :func:`gausslab.runs.records.write_samples` (binary COPY) against
   the ORM ``add_all`` baseline measured in the same run (and SQLAlchemy's executemany
   ``insert(Sample)`` for reference). Target ≥ 100 000 samples/s; the ratio is reported.
2. :func:`gausslab.runs.records.decimated_record` of a 10⁶-sample channel to 5000 points
   (M4 in SQL), fresh after the COPY (no statistics yet) and after ANALYZE; the portable
   path (fetch everything, M4 in numpy) as the baseline; then the overview of the
   completed record from its rollups (:mod:`gausslab.runs.rollups`). Target ≤ 300 ms.

The machine is shared (2 cores): the load average before and after is printed with the
figures, and each figure is the best and the median of several repetitions.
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

T0 = datetime(2026, 12, 13, tzinfo=UTC)
READINGS = 100_000  # × 3 channels per ingestion trial
BASELINE_READINGS = 10_000  # the ORM is slow: fewer, the rate is what counts
DECIMATE_SAMPLES = 1_000_000


def _cpu_model() -> str:
    with open("/proc/cpuinfo") as f:
        return next((line.split(":", 1)[1].strip() for line in f
                     if line.startswith("model name")), "unknown")


def make_run(session) -> int:
    from gausslab.auth.models import User
    from gausslab.lab.models import CoilAxis, CoilSystem
    from gausslab.runs.models import Run, RunState

    system = CoilSystem(name=f"bench {secrets.token_hex(3)}", kind="braunbek", axes=[CoilAxis(
        name="X", orientation="N-S", approx_constant_nt_per_a=46_500, resistance_ohm=13.3,
        max_current_a=1.2)])
    user = User(email=f"bench-{secrets.token_hex(3)}@lab.example", password_hash="-",
                role="technician")
    run = Run(procedure="coil_constant", state=RunState.acquired, coil_system=system,
              axis=system.axes[0], operator=user, station="bench",
              parameters={"dead_band_s": 3.0})
    session.add(run)
    session.commit()
    return run.id


def readings(n: int, *, seed: int = 0, rate_hz: float = 3.3):
    """SampleRows of n readings × (field_nt, current_a, quality), 20 s steps."""
    from gausslab.runs.records import SampleRow

    rng = np.random.default_rng(seed)
    t = T0 + timedelta(seconds=float(rng.uniform(0, 1)))
    step = timedelta(seconds=1 / rate_hz)
    field = (49_138 + np.cumsum(rng.normal(0, 0.02, n))).tolist()
    current = rng.normal(0.95, 1e-5, n).tolist()
    rows = []
    for i in range(n):
        at = t + i * step
        k = int(i / rate_hz // 20)
        rows += [SampleRow(at, "field_nt", field[i], k), SampleRow(at, "current_a", current[i], k),
                 SampleRow(at, "quality", 99.0, k)]
    return rows


def best_median(times):
    return min(times), float(np.median(times))


def bench_ingestion():
    from gausslab.runs.models import Sample
    from gausslab.runs.records import write_samples

    rows = readings(READINGS)
    base = readings(BASELINE_READINGS, seed=1)
    copy_s, orm_s, many_s = [], [], []
    with session_factory()() as session:
        for _ in range(3):
            run_id = make_run(session)
            t = time.perf_counter()
            write_samples(session, run_id, rows)
            session.commit()
            copy_s.append(time.perf_counter() - t)
        for _ in range(2):
            run_id = make_run(session)
            t = time.perf_counter()
            session.add_all([Sample(run_id=run_id, time=r.time, channel=r.channel, value=r.value,
                                    step=r.step) for r in base])
            session.commit()
            orm_s.append(time.perf_counter() - t)
            run_id = make_run(session)
            t = time.perf_counter()
            session.execute(insert(Sample), [
                {"run_id": run_id, "time": r.time, "channel": r.channel, "value": r.value,
                 "step": r.step} for r in base])
            session.commit()
            many_s.append(time.perf_counter() - t)
    copy_rate = len(rows) / min(copy_s)
    orm_rate = len(base) / min(orm_s)
    many_rate = len(base) / min(many_s)
    print("ingestion, samples/s (best of 3 / 2 trials; commit included):")
    print(f"  write_samples (COPY)       {copy_rate:>10,.0f}   {len(rows):,} samples, "
          f"median {len(rows) / float(np.median(copy_s)):,.0f}/s   (target 100,000)")
    print(f"  ORM add_all (baseline)     {orm_rate:>10,.0f}   {len(base):,} samples")
    print(f"  insert(Sample) executemany {many_rate:>10,.0f}   {len(base):,} samples")
    print(f"  COPY / add_all = {copy_rate / orm_rate:.0f}x, COPY / executemany = "
          f"{copy_rate / many_rate:.1f}x")


def bench_decimation():
    from gausslab.runs.records import SampleRow, decimated_record, write_samples

    rng = np.random.default_rng(2)
    n = DECIMATE_SAMPLES
    t_us = np.cumsum(rng.integers(50_000, 150_000, n))  # ~10 Hz, irregular: 28 h
    field = (49_000 + np.cumsum(rng.normal(0, 0.1, n))).tolist()
    with session_factory()() as session:
        run_id = make_run(session)
        t = time.perf_counter()
        written = write_samples(session, run_id, (
            SampleRow(T0 + timedelta(microseconds=int(u)), "field_nt", v, None)
            for u, v in zip(t_us.tolist(), field)))
        session.commit()
        load_s = time.perf_counter() - t
        print(f"decimated fetch of one channel of {written:,} samples to 5000 points "
              f"(loaded by COPY in {load_s:.1f} s = {written / load_s:,.0f} samples/s, "
              "generator input):")

        def fetch(**kwargs):
            t = time.perf_counter()
            record = decimated_record(session, run_id, channels=["field_nt"], max_points=5000,
                                      **kwargs)
            session.rollback()
            return time.perf_counter() - t, record

        fresh, record = fetch()
        channel = record.channels[0]
        assert channel.decimated and channel.n_samples == n and len(channel.time) <= 5000
        print(f"  SQL M4, first call, no statistics yet   {fresh * 1e3:7.0f} ms  "
              f"({len(channel.time)} points, {record.buckets} buckets)")
        with get_engine().connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text("VACUUM ANALYZE samples"))
        sql = best_median([fetch()[0] for _ in range(7)])
        print(f"  SQL M4 (after ANALYZE)     best {sql[0] * 1e3:6.0f} ms  median "
              f"{sql[1] * 1e3:6.0f} ms   (target 300 ms)")
        start = T0 + timedelta(microseconds=int(t_us[n // 2]))
        zoom = best_median([fetch(start=start, end=start + timedelta(hours=1))[0]
                            for _ in range(5)])
        print(f"  SQL, a 1-hour zoom (~36k)  best {zoom[0] * 1e3:6.0f} ms  median "
              f"{zoom[1] * 1e3:6.0f} ms")
        portable_s, portable = fetch(in_database=False)
        assert portable.channels == record.channels
        print(f"  portable path (numpy M4)   once {portable_s * 1e3:6.0f} ms  (baseline; "
              f"{portable_s / sql[0]:.0f}x the SQL M4, same points)")

        # What a completed run gets: its rollups, built once by the worker.
        from gausslab.runs import rollups

        t = time.perf_counter()
        fine = rollups.build(session, run_id)
        session.commit()
        build_s = time.perf_counter() - t
        rolled = best_median([fetch()[0] for _ in range(7)])
        _, overview = fetch()
        assert overview.channels[0].n_samples == n and len(overview.channels[0].time) <= 5000
        print(f"  rollups built once         {build_s * 1e3:6.0f} ms  ({fine:,} fine buckets)")
        print(f"  overview from the rollups  best {rolled[0] * 1e3:6.0f} ms  median "
              f"{rolled[1] * 1e3:6.0f} ms   (target 300 ms; {sql[0] / rolled[0]:.0f}x faster "
              "than the SQL M4 of the raw samples)")


def main() -> None:
    import platform

    import psycopg
    import sqlalchemy

    admin = create_engine(f"{SERVER}/postgres", isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{DB}"'))
        server = conn.execute(text("SHOW server_version")).scalar()
    try:
        upgrade()
        import gausslab.models  # noqa: F401

        print(f"machine: {os.cpu_count()} CPUs, {_cpu_model()}, PostgreSQL {server}, Python "
              f"{platform.python_version()}, psycopg {psycopg.__version__} "
              f"({psycopg.pq.__impl__}), SQLAlchemy {sqlalchemy.__version__}")
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        bench_ingestion()
        bench_decimation()
        print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    finally:
        get_engine().dispose()
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{DB}" WITH (FORCE)'))


if __name__ == "__main__":
    main()
