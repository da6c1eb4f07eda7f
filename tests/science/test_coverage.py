"""Coverage: over many simulated calibrations the true value lies in the stated 95 % interval.

Each test prints the observed rate (run with ``-s`` to see it).  Tolerances are set
from the binomial standard deviation sqrt(0.95*0.05/N) (about 3 of them).
"""

import math

import numpy as np
import pytest

from gausslab.science import montecarlo as mc
from gausslab.science.coil_constant import coil_constant_model, solve_coil_constant_sequence
from gausslab.science.gum import evaluate_budget
from gausslab.science.measurement import Magnetometer, Shunt, Voltmeter
from gausslab.science.orthogonality import (
    orthogonality_budget,
    orthogonality_fields,
    orthogonality_model,
    solve_orthogonality_batch,
)

pytestmark = pytest.mark.slow

S_TRUE = 46_498.0
ALONG_NT = 18_800.0
AMBIENT_NT = 49_160.0
PERP_NT = math.sqrt(AMBIENT_NT**2 - ALONG_NT**2)


def sequence(rng, *, repetitions, noise_nt, s_offsets=None, current_scale=1.0, field_offset=0.0):
    """Table 8 sequence: zero, +0.95 A, -0.95 A per repetition, plus a final zero step."""
    cur = np.tile([0.0, 0.95, -0.95], repetitions)
    rep = np.repeat(np.arange(repetitions), 3)
    cur, rep = np.append(cur, 0.0), np.append(rep, repetitions)
    s = S_TRUE + (0.0 if s_offsets is None else np.append(s_offsets, 0.0)[rep])
    field = np.hypot(cur * current_scale * s + ALONG_NT, PERP_NT) + field_offset
    field = field + rng.normal(0.0, noise_nt, field.size)
    return {"step_repetition": rep, "step_current_a": cur, "step_field_nt": field,
                "step_time_s": 20.0 * np.arange(cur.size) + 10.0}


def binomial_band(n, p=0.95, sigmas=3.0):
    half = sigmas * math.sqrt(p * (1 - p) / n)
    return p - half, p + half


def test_type_a_coverage_with_independent_repetitions():
    rng = np.random.default_rng(100)
    n_cal, hits = 1000, 0
    for _ in range(n_cal):
        res = solve_coil_constant_sequence(**sequence(rng, repetitions=20, noise_nt=1.0))
        hits += abs(res.constant_nt_per_a - S_TRUE) <= res.expanded_uncertainty_nt_per_a(k=None)
    rate = hits / n_cal
    print(f"\ncoil constant, type A, independent repetitions: coverage {rate:.3f} (N={n_cal})")
    low, high = binomial_band(n_cal)
    assert low - 0.01 <= rate <= high  # n_eff from a noisy r1 errs on the safe side


def test_type_a_coverage_with_drifting_repetitions_needs_the_effective_n():
    rng = np.random.default_rng(101)
    n_cal, hits_naive, hits_eff = 600, 0, 0
    for _ in range(n_cal):
        drift = np.zeros(50)
        for k in range(1, 50):  # AR(1) drift of the per-repetition constant, rho = 0.8
            drift[k] = 0.8 * drift[k - 1] + rng.normal(0.0, 1.0)
        res = solve_coil_constant_sequence(**sequence(rng, repetitions=50, noise_nt=0.3, s_offsets=drift))
        err = abs(res.constant_nt_per_a - S_TRUE)
        hits_naive += err <= 2.0 * res.std_error_nt_per_a  # treating repetitions as independent
        hits_eff += err <= res.expanded_uncertainty_nt_per_a(k=None)
    naive, eff = hits_naive / n_cal, hits_eff / n_cal
    print(f"\ncoil constant, AR(1) drift rho=0.8: coverage s/sqrt(n) {naive:.3f}, "
          f"s/sqrt(n_eff) with t {eff:.3f} (N={n_cal})")
    assert naive < 0.75
    assert eff > naive + 0.1 and eff > 0.85


def test_chain_budget_coverage_with_systematic_errors():
    """True systematic errors drawn per calibration from the declared PDFs, the analyst
    uses the nominal instruments, the type B chain budget and the type A of the mean."""
    rng = np.random.default_rng(102)
    shunt = Shunt(resistance_ohm=1.0, expanded_uncertainty_ohm=8e-6)  # u = 4 ppm
    voltmeter = Voltmeter(range_v=1.0, gain_ppm=6.0, range_ppm=0.3)
    magnetometer = Magnetometer(accuracy_nt=1.0, ambient_stability_nt=0.0)
    n_cal, hits = 600, 0
    for _ in range(n_cal):
        r_true = 1.0 + 4e-6 * rng.normal()
        gain = rng.uniform(-6e-6, 6e-6)
        offset_b = rng.uniform(-1.0, 1.0)
        # the source drives I; the voltmeter reads V = I*R_true*(1 + gain); analyst uses R = 1
        seq = sequence(rng, repetitions=20, noise_nt=1.0, field_offset=offset_b)
        scale = r_true * (1 + gain)
        seq["step_current_a"] = seq["step_current_a"] * scale
        res = solve_coil_constant_sequence(**seq)
        v1, v2, b1, b2, be = np.nanmean(res.level_current_a[:, 0]), np.nanmean(res.level_current_a[:, 1]), \
            np.nanmean(res.level_field_nt[:, 0]), np.nanmean(res.level_field_nt[:, 1]), \
            np.nanmean(res.level_ambient_nt)
        budget = evaluate_budget(model=coil_constant_model(
            voltage1_v=v1, voltage2_v=v2, shunt=shunt, voltmeter=voltmeter, field1_nt=b1, field2_nt=b2,
            ambient_nt=be, magnetometer=magnetometer, voltmeter_errors="shared",
            repeatability_nt_per_a=res.std_error_effective_nt_per_a,
            repeatability_dof=res.degrees_of_freedom))
        u = budget.expanded_uncertainty(p=0.95)
        hits += abs(res.constant_nt_per_a - S_TRUE) <= u
    rate = hits / n_cal
    print(f"\ncoil constant, measurement-chain budget + type A: coverage {rate:.3f} (N={n_cal})")
    low, high = binomial_band(n_cal)
    assert low <= rate <= high + 0.02  # rectangular-dominated budgets over-cover slightly


PTB_XY = {"currents": np.array([[-0.96, 1.2], [-0.95, 1.3], [0.8, 1.3], [0.9, -1.5]]),
              "constants": np.array([46_498.16, 48_143.03])}
TRUTH = {"angle_deg": 90.0067, "ambient_elevation_deg": 67.5, "ambient_azimuth_deg": -0.6}
U = {"current_u_a": 5e-6, "field_u_nt": 1.2, "ambient_u_nt": 1.2, "constants_u_nt_per_a": np.array([1.07, 1.15])}


def simulated_orthogonality(rng, n):
    """n calibrations: readings = truth + errors drawn from the declared (normal) PDFs."""
    cur, s = PTB_XY["currents"], PTB_XY["constants"]
    true_fields = orthogonality_fields(currents_a=cur, constants_nt_per_a=s, ambient_nt=AMBIENT_NT, **TRUTH)
    return {
        "currents_a": cur[None] + U["current_u_a"] * rng.normal(size=(n, 4, 2)),
        "field_nt": true_fields[None] + U["field_u_nt"] * rng.normal(size=(n, 4)),
        "ambient_nt": AMBIENT_NT + U["ambient_u_nt"] * rng.normal(size=n),
        "constants_nt_per_a": s[None] + U["constants_u_nt_per_a"] * rng.normal(size=(n, 2))}


def test_orthogonality_gum_and_monte_carlo_coverage():
    rng = np.random.default_rng(103)
    n_cal = 1000
    sim = simulated_orthogonality(rng, n_cal)
    est = solve_orthogonality_batch(**sim)
    assert est.failed == 0
    hits_gum, hits_mc, n_mc = 0, 0, 150
    for j in range(n_cal):
        model = orthogonality_model(currents_a=sim["currents_a"][j], field_nt=sim["field_nt"][j],
                                    ambient_nt=float(sim["ambient_nt"][j]),
                                    constants_nt_per_a=sim["constants_nt_per_a"][j], **U)
        budget = orthogonality_budget(model=model)
        hits_gum += abs(budget.estimate - TRUTH["angle_deg"]) <= budget.expanded_uncertainty()
        if j < n_mc:
            res = mc.run(model=model, trials=20_000, seed=j)
            hits_mc += res.interval[0] <= TRUTH["angle_deg"] <= res.interval[1]
    gum_rate, mc_rate = hits_gum / n_cal, hits_mc / n_mc
    print(f"\northogonality PTB X-Y: GUM coverage {gum_rate:.3f} (N={n_cal}), "
          f"Monte Carlo coverage {mc_rate:.3f} (N={n_mc})")
    low, high = binomial_band(n_cal)
    assert low <= gum_rate <= high
    low, high = binomial_band(n_mc)
    assert low <= mc_rate <= high
