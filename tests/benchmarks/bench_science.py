"""Benchmarks of the science core; run ``python tests/benchmarks/bench_science.py``.

Prints a table.  Wall times are the best of several repeats (the machine may be
shared); numba JIT compile time is excluded from the Monte Carlo figures and
reported separately (first call with an empty cache, and loading the cache).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

PTB_XY_CURRENTS = np.array([[-0.96, 1.2], [-0.95, 1.3], [0.8, 1.3], [0.9, -1.5]])
PTB_XY_FIELDS = 1000.0 * np.array([77.80, 81.27, 95.41, 104.58])
PTB_CONSTANTS = np.array([46_498.16, 48_143.03])
R_A, R_B = 1.0003175, 0.0999381


def orthogonality_model():
    from gausslab.science.measurement import Magnetometer, Shunt, Voltmeter
    from gausslab.science.orthogonality import orthogonality_chain_model

    return orthogonality_chain_model(
        voltages_v=PTB_XY_CURRENTS * [R_A, R_B], shunts=(Shunt(R_A, 1e-6), Shunt(R_B, 5e-6)),
        voltmeters=(Voltmeter(), Voltmeter()), field_nt=PTB_XY_FIELDS, ambient_nt=49_160.0,
        magnetometer=Magnetometer(0.1, 2.0), constants_nt_per_a=PTB_CONSTANTS,
        constants_u_nt_per_a=[1.07, 1.15])


def coil_model():
    from gausslab.science.coil_constant import coil_constant_model
    from gausslab.science.measurement import Magnetometer, Shunt, Voltmeter

    return coil_constant_model(voltage1_v=0.95 * R_A, voltage2_v=-0.95 * R_A, shunt=Shunt(R_A, 1e-6),
                               voltmeter=Voltmeter(), field1_nt=77_650.0, field2_nt=52_020.0,
                               ambient_nt=49_160.0, magnetometer=Magnetometer(0.1, 2.0))


def best_of(fn, repeats):
    """Best wall time of ``repeats`` calls, the process CPU time of that call, the result."""
    best, cpu, result = math.inf, math.nan, None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        wall = time.perf_counter() - t
        if wall < best:
            best, cpu = wall, time.process_time() - c
    return best, cpu, result


def first_call_seconds(cache_dir: str | None) -> float:
    """Import + first batched solve in a fresh interpreter (compile, or load the cache)."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    code = ("import time, numpy as np; t = time.perf_counter(); "
            "from gausslab.science.orthogonality import solve_orthogonality_batch as s; "
            "s(currents_a=np.ones((1, 4, 2)) * [[1, 1], [1, -1], [-1, 1], [-2, -1]], "
            "field_nt=np.full((1, 4), 7e4), ambient_nt=5e4, constants_nt_per_a=[5e4, 5e4]); "
            "s(currents_a=np.ones((6000, 4, 2)), field_nt=np.full((6000, 4), 7e4), ambient_nt=5e4, "
            "constants_nt_per_a=[5e4, 5e4]); print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return float(out.stdout.strip().splitlines()[-1])


def scipy_loop_seconds_per_trial(n_trials: int) -> tuple[float, float]:
    """Per-trial least_squares (LM, analytic Jacobian) from the nominal solution, and the
    library's multi-start solve_orthogonality, on sampled inputs of the same model."""
    from scipy.optimize import least_squares

    from gausslab.science import montecarlo as mc
    from gausslab.science.orthogonality import _angles_model, solve_orthogonality

    model = orthogonality_model()
    values = mc.sample_inputs(model=model, seed=99, block=0, size=n_trials)
    ph = model.function.to_physical(values)
    nominal = solve_orthogonality(currents_a=PTB_XY_CURRENTS, field_nt=PTB_XY_FIELDS, ambient_nt=49_160.0,
                                  constants_nt_per_a=PTB_CONSTANTS)
    x0 = np.radians([nominal.angle_deg, nominal.ambient_elevation_deg, nominal.ambient_azimuth_deg])

    def one(j):
        a, b = ph.constant_a[j] * ph.current_a_a[:, j], ph.constant_b[j] * ph.current_b_a[:, j]
        e, f = ph.ambient_nt[j], ph.field_nt[:, j]
        return least_squares(lambda t: _angles_model(t, a, b, e)[0] - f, x0,
                             jac=lambda t: _angles_model(t, a, b, e)[1], method="lm").x[0]

    t = time.perf_counter()
    for j in range(n_trials):
        one(j)
    single = (time.perf_counter() - t) / n_trials
    n_multi = max(50, n_trials // 10)
    t = time.perf_counter()
    for j in range(n_multi):
        solve_orthogonality(currents_a=np.column_stack([ph.current_a_a[:, j], ph.current_b_a[:, j]]),
                            field_nt=ph.field_nt[:, j], ambient_nt=float(ph.ambient_nt[j]),
                            constants_nt_per_a=[ph.constant_a[j], ph.constant_b[j]])
    multi = (time.perf_counter() - t) / n_multi
    return single, multi


def memory_child(trials: int) -> None:
    """Run a chunked 10^7-trial Monte Carlo and print its memory figures as JSON."""
    from gausslab.science import montecarlo as mc

    model = orthogonality_model()
    mc.run(model=model, trials=200_000, seed=0)  # JIT/cache load outside the measurement
    tracemalloc.start()
    t = time.perf_counter()
    res = mc.run_chunked(model=model, trials=trials, seed=1, chunk_blocks=10)
    wall = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(json.dumps({"wall_s": wall, "tracemalloc_peak_mb": peak / 2**20,
                          "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                          "trials": res.trials, "failed": res.failed, "u": res.standard_uncertainty}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scipy-trials", type=int, default=2000)
    parser.add_argument("--memory-trials", type=int, default=10_000_000)
    parser.add_argument("--memory-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        memory_child(args.memory_trials)
        return

    import numba

    from gausslab.science import montecarlo as mc

    with open("/proc/cpuinfo") as info:
        cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")),
                   platform.processor())
    rows: list[tuple[str, str, str]] = []
    print(f"CPU: {cpu}; nproc {os.cpu_count()}; numba {numba.__version__} "
          f"threads {numba.get_num_threads()}; load average {os.getloadavg()[0]:.2f}")

    with tempfile.TemporaryDirectory() as empty_cache:
        compile_s = first_call_seconds(empty_cache)
    cached_s = first_call_seconds(None)
    rows.append(("numba first call, empty cache (compile)", f"{compile_s:.2f} s", "excluded below"))
    rows.append(("numba first call, cache=True (load)", f"{cached_s:.2f} s", "excluded below"))

    ortho = orthogonality_model()
    mc.run(model=ortho, trials=200_000, seed=0)  # warm
    t_ortho, cpu, res = best_of(lambda: mc.run(model=ortho, trials=1_000_000, seed=1), args.repeats)
    rows.append(("orthogonality MC, 10^6 trials (18 inputs, sample + solve)", f"{t_ortho:.3f} s",
                 (f"target <= 0.5 s; CPU {cpu:.2f} s; failed {res.failed}; "
                 f"u = {res.standard_uncertainty:.2e} deg")))

    single, multi = scipy_loop_seconds_per_trial(args.scipy_trials)
    rows.append((f"scipy least_squares per trial (LM, {args.scipy_trials} trials)", f"{1e3 * single:.3f} ms",
                 f"10^6 extrapolated {single * 1e6:.0f} s; ratio {single * 1e6 / t_ortho:.0f}x (aim >= 500x)"))
    rows.append(("solve_orthogonality per trial (13 starts)", f"{1e3 * multi:.2f} ms",
                 f"10^6 extrapolated {multi * 1e6 / 60:.0f} min; ratio {multi * 1e6 / t_ortho:.0f}x"))

    coil = coil_model()
    mc.run(model=coil, trials=100_000, seed=0)
    t_coil, cpu, res = best_of(lambda: mc.run(model=coil, trials=1_000_000, seed=2), args.repeats)
    rows.append(("coil-constant MC, 10^6 trials (7 inputs)", f"{t_coil:.3f} s",
                 f"target <= 0.2 s; CPU {cpu:.2f} s; u = {res.standard_uncertainty:.3f} nT/A"))

    for name, model in (("coil constant", coil), ("orthogonality", ortho)):
        t = time.perf_counter()
        res = mc.run_adaptive(model=model, seed=3, n_dig=2)
        rows.append((f"adaptive MC to 2 significant digits, {name}", f"{time.perf_counter() - t:.2f} s",
                     (f"M = {res.trials}; u = {res.standard_uncertainty:.3g}, "
                      f"delta = {res.numerical_tolerance:.1g}; converged {res.adaptive_converged}")))

    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--memory-child",
                          "--memory-trials", str(args.memory_trials)],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    mem = json.loads(out.stdout.strip().splitlines()[-1])
    rows.append((f"orthogonality MC, {mem['trials']:.0e} trials chunked", f"{mem['wall_s']:.2f} s",
                 (f"tracemalloc peak {mem['tracemalloc_peak_mb']:.0f} MB; process max RSS "
                  f"{mem['maxrss_mb']:.0f} MB (target < 1 GB); failed {mem['failed']}")))

    width = max(len(r[0]) for r in rows)
    print(f"{'benchmark'.ljust(width)}  {'time':>10}  notes")
    print("-" * (width + 60))
    for name, value, note in rows:
        print(f"{name.ljust(width)}  {value:>10}  {note}")


if __name__ == "__main__":
    main()
