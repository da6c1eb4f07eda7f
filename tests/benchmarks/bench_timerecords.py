"""Benchmark: segmentation + step statistics (+ coil-constant solve) of a 50-repetition run.

Run as a script (prints figures and the machine)::

    .venv/bin/python tests/benchmarks/bench_timerecords.py

or with pytest-benchmark (pyproject's addopts skip benchmarks, so clear them)::

    .venv/bin/pytest tests/benchmarks/bench_timerecords.py -o addopts= --benchmark-enable

Record: 50 × (zero, +I, −I), 20 s per step at 3.3 samples/s ≈ 9 900 samples, a 3 s
dead band after each switch. Target ≤ 0.2 s for the whole pipeline.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from gausslab.science import timerecords as tr
from gausslab.science.coil_constant import solve_coil_constant_sequence

REPETITIONS = 50
STEP_S = 20.0
RATE_HZ = 3.3
DEAD_BAND_S = 3.0
CONSTANT_NT_PER_A = 78_788.0
CURRENT_A = 0.6


def make_run(seed: int = 0):
    rng = np.random.default_rng(seed)
    levels = np.tile([0.0, CURRENT_A, -CURRENT_A], REPETITIONS)
    n_steps = len(levels)
    start = np.arange(n_steps) * STEP_S
    end = start + STEP_S
    t = np.arange(0.0, n_steps * STEP_S, 1.0 / RATE_HZ) + rng.uniform(0, 0.01)
    step_of_sample = np.minimum((t // STEP_S).astype(int), n_steps - 1)
    current = levels[step_of_sample] + rng.normal(0, 2e-5, len(t))
    ambient = 49_000.0 + np.cumsum(rng.normal(0, 0.02, len(t)))
    eps = np.radians(35.0)
    field = np.hypot(current * CONSTANT_NT_PER_A + ambient * np.sin(eps), ambient * np.cos(eps))
    field += rng.normal(0, 0.05, len(t))
    return {"time_s": t, "current_a": current, "field_nt": field, "step_start_s": start,
            "step_end_s": end, "levels": levels}


def pipeline(run):
    idx = tr.segment_by_schedule(time_s=run["time_s"], step_start_s=run["step_start_s"],
                                 step_end_s=run["step_end_s"], dead_band_s=DEAD_BAND_S)
    n_steps = len(run["step_start_s"])
    field = tr.step_statistics(time_s=run["time_s"], values=run["field_nt"], step_index=idx,
                               n_steps=n_steps)
    current = tr.step_statistics(time_s=run["time_s"], values=run["current_a"], step_index=idx,
                                 n_steps=n_steps)
    result = solve_coil_constant_sequence(
        step_repetition=np.arange(n_steps) // 3, step_current_a=current.mean,
        step_field_nt=field.mean, step_time_s=field.mid_time_s)
    return field, current, result


def _best_of(fn, *, repeat=20):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def test_benchmark_pipeline(benchmark):
    run = make_run()
    field, _, result = benchmark(pipeline, run)
    assert np.all(field.count > 0)
    assert abs(result.constant_nt_per_a / CONSTANT_NT_PER_A - 1) < 1e-5


def main():
    run = make_run()
    n = len(run["time_s"])
    pipeline(run)  # warm-up (imports, caches)
    seg = _best_of(lambda: tr.segment_by_schedule(
        time_s=run["time_s"], step_start_s=run["step_start_s"], step_end_s=run["step_end_s"],
        dead_band_s=DEAD_BAND_S))
    idx = tr.segment_by_schedule(time_s=run["time_s"], step_start_s=run["step_start_s"],
                                 step_end_s=run["step_end_s"], dead_band_s=DEAD_BAND_S)
    stats = _best_of(lambda: tr.step_statistics(time_s=run["time_s"], values=run["field_nt"],
                                                step_index=idx, n_steps=len(run["levels"])))
    mad = _best_of(lambda: tr.screen_outliers_mad(values=run["field_nt"], step_index=idx,
                                                  n_steps=len(run["levels"])))
    total = _best_of(lambda: pipeline(run))
    field, _, result = pipeline(run)
    print(f"machine: {os.cpu_count()} CPUs, {_cpu_model()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"record: {n} samples, {len(run['levels'])} steps, {int(field.count.mean())} "
          "samples/step after the dead band")
    print(f"segment_by_schedule          best {seg[0] * 1e3:7.3f} ms  median {seg[1] * 1e3:7.3f} ms")
    print(f"step_statistics (one signal) best {stats[0] * 1e3:7.3f} ms  median "
          f"{stats[1] * 1e3:7.3f} ms")
    print(f"screen_outliers_mad (info)   best {mad[0] * 1e3:7.3f} ms  median {mad[1] * 1e3:7.3f} ms")
    print(f"{'segment + 2×stats + solve':28s} best {total[0] * 1e3:7.3f} ms  median {total[1] * 1e3:7.3f} ms  "
          f"(target 200 ms)")
    print(f"coil constant: {result.constant_nt_per_a:.3f} nT/A (true {CONSTANT_NT_PER_A}), "
          f"s = {result.std_dev_nt_per_a:.4f} nT/A, n = {result.n}")


if __name__ == "__main__":
    main()
