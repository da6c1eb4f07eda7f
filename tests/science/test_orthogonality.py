"""Orthogonality of two coil axes (SCIENCE §2): corrected model, solvers, uncertainty."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import least_squares

from gausslab.science import montecarlo as mc
from gausslab.science.gum import evaluate_budget
from gausslab.science.measurement import Magnetometer, Shunt, Voltmeter
from gausslab.science.orthogonality import (
    STATUS_BOUNDARY,
    STATUS_FAILED,
    orthogonality_budget,
    orthogonality_chain_model,
    orthogonality_fields,
    orthogonality_model,
    physical_sensitivities,
    solve_orthogonality,
    solve_orthogonality_batch,
)

# Table 14 constants (nT/A), B_E = 49 160 nT, Tables 15-17 (currents A, fields µT -> nT)
PTB_CONSTANTS = {"X": 46_498.16, "Y": 48_143.03, "Z": 49_848.24}
PTB_AMBIENT_NT = 49_160.0
PTB_SEQUENCES = {
    ("X", "Y"): ([-0.96, -0.95, 0.8, 0.9], [1.2, 1.3, 1.3, -1.5], [77.80, 81.27, 95.41, 104.58]),
    ("X", "Z"): ([-1.75, 1.2, -1.4, 1.2], [-0.9, -0.8, 0.8, 0.6], [62.71, 74.98, 96.99, 106.07]),
    ("Y", "Z"): ([1.4, -1.6, 1.2, -1.3], [-0.95, -0.9, 0.5, 0.8], [71.43, 80.43, 92.14, 106.35]),
}
PTB_TABLE18_DEG = {("X", "Y"): 90.0067, ("X", "Z"): 89.9813, ("Y", "Z"): 89.9963}


def ptb(pair):
    ia, ib, f = PTB_SEQUENCES[pair]
    return {"currents_a": np.column_stack([ia, ib]), "field_nt": 1000.0 * np.array(f),
                "ambient_nt": PTB_AMBIENT_NT,
                "constants_nt_per_a": np.array([PTB_CONSTANTS[pair[0]], PTB_CONSTANTS[pair[1]]])}


@pytest.mark.parametrize("pair", list(PTB_SEQUENCES))
def test_ptb_tables_15_to_17_reproduce_table18(pair):
    res = solve_orthogonality(**ptb(pair))
    # printed inputs rounded to 10 nT and a single B_E: agreement to a few tenths of a degree
    assert abs(res.angle_deg - PTB_TABLE18_DEG[pair]) < 0.25
    assert res.degrees_of_freedom == 1


def test_ptb_ambient_elevation_matches_site_geometry():
    # X-Y is the horizontal plane: |delta| = inclination 67.5 deg (thesis 3.5)
    assert abs(solve_orthogonality(**ptb(("X", "Y"))).ambient_elevation_deg - 67.5) < 0.5
    # X-Z (N-S vertical plane) nearly contains the field (E-W component ~0, Table 12)
    assert solve_orthogonality(**ptb(("X", "Z"))).ambient_elevation_deg < 10.0
    # Y-Z: out of plane is the N-S component, asin(18 800/49 160) = 22.5 deg
    assert abs(solve_orthogonality(**ptb(("Y", "Z"))).ambient_elevation_deg - 22.5) < 10.0


def printed_eq21_fit(currents_a, field_nt, ambient_nt, constants_nt_per_a):
    """The thesis's eq. 21 as printed, last term (B_E*cos(delta))^2, lowest cost of a grid."""
    a, b = constants_nt_per_a[0] * currents_a[:, 0], constants_nt_per_a[1] * currents_a[:, 1]
    e = ambient_nt

    def residual(t):
        al, de, ga = t
        return np.sqrt((a + b * np.cos(al) + e * np.cos(de) * np.cos(ga)) ** 2
                       + (b * np.sin(al) + e * np.cos(de) * np.sin(ga)) ** 2
                       + (e * np.cos(de)) ** 2) - field_nt

    best = min((least_squares(residual, np.radians([al, de, ga]), method="lm")
                for al in (60, 90, 120) for de in (0, 20, 45, 70, 89) for ga in range(-180, 180, 30)),
               key=lambda fit: fit.cost)
    return math.degrees(best.x[0]) % 360, float(np.sqrt(np.mean(best.fun**2)))


@pytest.mark.parametrize("pair", list(PTB_SEQUENCES))
def test_printed_eq21_fails_on_the_same_data(pair):
    corrected = solve_orthogonality(**ptb(pair))
    _, printed_rms = printed_eq21_fit(**ptb(pair))
    assert printed_rms > 250.0  # nT, against 2-180 nT for the corrected model
    assert printed_rms > 20 * corrected.residual_rms_nt
    if pair == ("X", "Y"):  # where the corrected model fits to 2 nT, the printed one is off by 8 deg
        assert corrected.residual_rms_nt < 3.0
        angle, _ = printed_eq21_fit(**ptb(pair))
        assert abs(angle - 90.0) > 5.0


# -- simulated data ---------------------------------------------------------------------------
CURRENTS_8 = np.array([[s1 * i1, s2 * i2] for i1, i2 in ((0.9, 1.2), (0.5, 0.7))
                       for s1 in (1, -1) for s2 in (1, -1)])
TRUTH = {"angle_deg": 90.0123, "ambient_elevation_deg": 33.0, "ambient_azimuth_deg": -61.0}


def simulate(*, currents=CURRENTS_8, noise_nt=0.5, seed=0, constants=(46_500.0, 48_100.0),
             ambient_nt=49_160.0, truth=TRUTH):
    rng = np.random.default_rng(seed)
    f = orthogonality_fields(currents_a=currents, constants_nt_per_a=constants,
                             ambient_nt=ambient_nt, **truth)
    return {"currents_a": currents, "field_nt": f + rng.normal(0, noise_nt, f.size),
                "ambient_nt": ambient_nt, "constants_nt_per_a": np.array(constants)}


def test_noise_free_data_are_recovered_exactly_by_both_solvers():
    data = simulate(noise_nt=0.0)
    res = solve_orthogonality(**data)
    assert_allclose([res.angle_deg, res.ambient_elevation_deg, res.ambient_azimuth_deg],
                    list(TRUTH.values()), atol=1e-8)
    assert res.residual_rms_nt < 1e-6
    batch = solve_orthogonality_batch(currents_a=data["currents_a"][None], field_nt=data["field_nt"][None],
                                      ambient_nt=data["ambient_nt"], constants_nt_per_a=data["constants_nt_per_a"])
    assert_allclose(batch.angle_deg, TRUTH["angle_deg"], atol=1e-8)
    assert_allclose(batch.ambient_azimuth_deg, TRUTH["ambient_azimuth_deg"], atol=1e-8)


def test_batch_solver_agrees_with_least_squares_including_boundary_cases():
    rng = np.random.default_rng(1)
    n = 120
    sets = []
    for j in range(n):
        truth = {"angle_deg": 90 + rng.normal(0, 0.5),
                     "ambient_elevation_deg": 0.0 if j % 3 == 0 else rng.uniform(0, 89),
                     "ambient_azimuth_deg": rng.uniform(-180, 180)}
        sets.append(simulate(currents=ptb(("X", "Y"))["currents_a"], noise_nt=2.0, seed=j,
                             constants=(46_498.16, 48_143.03), ambient_nt=49_160 + rng.normal(0, 50),
                             truth=truth))
    batch = solve_orthogonality_batch(
        currents_a=np.stack([s["currents_a"] for s in sets]), field_nt=np.stack([s["field_nt"] for s in sets]),
        ambient_nt=np.array([s["ambient_nt"] for s in sets]),
        constants_nt_per_a=np.stack([s["constants_nt_per_a"] for s in sets]))
    reference = [solve_orthogonality(**s) for s in sets]
    assert batch.failed == 0
    assert np.count_nonzero(batch.status == STATUS_BOUNDARY) > 10  # delta = 0 truth, noisy data
    assert_allclose(batch.angle_deg, [r.angle_deg for r in reference], atol=1e-6)
    assert_allclose(batch.ambient_elevation_deg, [r.ambient_elevation_deg for r in reference], atol=1e-4)
    assert_allclose(batch.residual_rms_nt, [r.residual_rms_nt for r in reference], rtol=1e-6)


def test_noisy_recovery_within_stated_uncertainty():
    data = simulate(noise_nt=0.5, seed=3)
    res = solve_orthogonality(**data, noise_nt=0.5)
    assert res.accepted and res.rejection_reason is None
    model = orthogonality_model(**data, current_u_a=0.0, field_u_nt=0.5, ambient_u_nt=1e-9,
                                constants_u_nt_per_a=[1e-9, 1e-9])
    u = orthogonality_budget(model=model).combined_standard_uncertainty
    assert 1e-4 < u < 0.01
    assert abs(res.angle_deg - TRUTH["angle_deg"]) < 4 * u
    assert 0.2 < res.residual_rms_nt < 0.8  # ~ noise * sqrt((K - 3)/K)


def test_fit_far_above_noise_is_flagged_not_accepted():
    data = simulate(noise_nt=0.5, seed=4)
    wrong = dict(data, constants_nt_per_a=data["constants_nt_per_a"] * [1.0, 1.01])  # S_B 1 % off
    res = solve_orthogonality(**wrong, noise_nt=0.5)
    assert not res.accepted
    assert "residual rms" in res.rejection_reason and "noise 0.5 nT" in res.rejection_reason
    assert res.residual_rms_nt > 2.5
    assert solve_orthogonality(**data, noise_nt=0.5).accepted


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"field_nt": np.array([7e4, np.nan, 8e4, 9e4, 7e4, 8e4, 9e4, 8e4])}, "NaN"),
        ({"currents_a": np.array([[1.0, 1.0], [1.0, -1.0], [0.0, 1.0], [1.0, 0.0]]),
              "field_nt": np.full(4, 7e4)}, "at least 3"),
        ({"currents_a": np.array([[1.0, 1.0], [2.0, 2.0], [-1.0, -1.0], [0.5, 0.5]] * 2)}, "degenerate"),
        ({"constants_nt_per_a": np.array([46_500.0, -1.0])}, "> 0"),
        ({"ambient_nt": float("nan")}, "ambient_nt"),
        ({"field_nt": np.zeros(3)}, "shape"),
    ],
)
def test_bad_input_raises_a_precise_value_error(change, message):
    data = simulate()
    with pytest.raises(ValueError, match=message):
        solve_orthogonality(**{**data, **change})


def test_non_converged_trials_are_flagged():
    good = simulate(noise_nt=0.0)
    # parallel axes plus noise: the least-squares optimum needs cos(alpha) > 1
    parallel = simulate(noise_nt=0.5, seed=2, truth={"angle_deg": 0.0, "ambient_elevation_deg": 30.0,
                                                          "ambient_azimuth_deg": 40.0})
    fields = np.stack([good["field_nt"], parallel["field_nt"], np.full(8, np.nan), good["field_nt"]])
    batch = solve_orthogonality_batch(currents_a=np.stack([good["currents_a"]] * 4), field_nt=fields,
                                      ambient_nt=good["ambient_nt"],
                                      constants_nt_per_a=good["constants_nt_per_a"])
    assert list(batch.status == STATUS_FAILED) == [False, True, True, False] and batch.failed == 2
    assert np.isnan(batch.angle_deg[1:3]).all() and np.isfinite(batch.angle_deg[[0, 3]]).all()


# -- uncertainty -------------------------------------------------------------------------------
def numerical_alpha_derivatives(data, h_rel=1e-6):
    """Central differences of the full least-squares solve w.r.t. I_A, I_B, B, B_E, S_A, S_B."""
    x = np.concatenate([data["currents_a"][:, 0], data["currents_a"][:, 1], data["field_nt"],
                        [data["ambient_nt"]], data["constants_nt_per_a"]])
    k = data["field_nt"].size

    def alpha(v):
        return solve_orthogonality(currents_a=np.column_stack([v[:k], v[k:2 * k]]), field_nt=v[2 * k:3 * k],
                                   ambient_nt=v[3 * k], constants_nt_per_a=v[3 * k + 1:]).angle_deg

    out = []
    for j in range(x.size):
        h = h_rel * abs(x[j])
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        out.append((alpha(up) - alpha(down)) / (2 * h))
    return np.array(out)


def test_implicit_function_sensitivities_match_numerical_derivatives_of_the_solve():
    data = simulate(noise_nt=0.05, seed=5)  # small residuals: the Gauss–Newton form is accurate
    analytic = physical_sensitivities(**data)
    numerical = numerical_alpha_derivatives(data)
    assert_allclose(analytic, numerical, rtol=2e-4, atol=2e-4 * np.abs(numerical).max())


def test_boundary_solution_sensitivities_match_numerical_derivatives():
    # ambient in the plane of the axes; with this noise the optimum wants cos(delta) > 1
    truth = {"angle_deg": 89.99, "ambient_elevation_deg": 0.0, "ambient_azimuth_deg": 40.0}
    data = simulate(noise_nt=0.05, truth=truth, seed=1)
    sol = solve_orthogonality_batch(currents_a=data["currents_a"][None], field_nt=data["field_nt"][None],
                                    ambient_nt=data["ambient_nt"], constants_nt_per_a=data["constants_nt_per_a"])
    assert sol.status[0] == STATUS_BOUNDARY and sol.ambient_elevation_deg[0] == 0.0
    analytic = physical_sensitivities(**data)
    numerical = numerical_alpha_derivatives(data, h_rel=1e-8)
    assert_allclose(analytic, numerical, rtol=1e-3, atol=1e-3 * np.abs(numerical).max())


def test_chain_budget_sensitivities_match_central_differences_through_the_solve():
    pair = ("X", "Y")
    data = ptb(pair)
    model = orthogonality_chain_model(
        voltages_v=data["currents_a"] * [1.0003175, 0.0999381],
        shunts=(Shunt(1.0003175, 1e-6), Shunt(0.0999381, 5e-6)), voltmeters=(Voltmeter(), Voltmeter()),
        field_nt=data["field_nt"], ambient_nt=PTB_AMBIENT_NT, magnetometer=Magnetometer(0.1, 2.0),
        constants_nt_per_a=data["constants_nt_per_a"], constants_u_nt_per_a=[1.07, 1.15])
    budget = orthogonality_budget(model=model)
    central = evaluate_budget(model=model, method="central")  # finite differences of the batched solve
    assert_allclose(budget.estimate, solve_orthogonality(**data).angle_deg, atol=1e-8)
    assert_allclose(budget.sensitivities, central.sensitivities, rtol=1e-3,
                    atol=1e-3 * np.abs(central.sensitivities).max())
    rows = {r.quantity: r for r in budget.rows}
    # shared shunt and shared magnetometer offset are single inputs with their own rows
    assert {"R_A", "R_B", "B_offset"} <= set(rows)
    assert_allclose(sum(r.share for r in budget.rows), 1.0)
    # type B of the order of Table 18 (30-33 ppm of 90 deg = 0.003 deg)
    assert 0.001 < budget.combined_standard_uncertainty < 0.01


def test_monte_carlo_agrees_with_gum_for_ptb_xy_and_counts_failures():
    data = ptb(("X", "Y"))
    model = orthogonality_model(**data, current_u_a=5e-6, field_u_nt=1.2, ambient_u_nt=1.2,
                                constants_u_nt_per_a=[1.07, 1.15])
    gum = orthogonality_budget(model=model)
    res = mc.run(model=model, trials=200_000, seed=10)
    assert res.failed == 0
    assert_allclose(res.mean, gum.estimate, atol=0.05 * gum.combined_standard_uncertainty)
    assert_allclose(res.standard_uncertainty, gum.combined_standard_uncertainty, rtol=0.02)
    check = mc.validate_gum(estimate=gum.estimate, standard_uncertainty=gum.combined_standard_uncertainty,
                            expanded_uncertainty=gum.expanded_uncertainty(), mc=res, n_dig=1)
    assert check.validated, check


def test_niemegk_like_system_recovers_table21_angles():
    """Niemegk geometry (Tables 19-21): small constants, B_E from Table 19, 0.1 nT noise."""
    constants = {"X": 8_506.3, "Y": 8_132.2, "Z": 5_499.1}
    ambient_vec = {"X": 18_900.0, "Y": 0.0, "Z": 45_300.0}
    table21 = {("X", "Y"): 89.91, ("X", "Z"): 89.98, ("Y", "Z"): 89.92}
    e = math.sqrt(sum(v**2 for v in ambient_vec.values()))
    for n, ((p, q), angle) in enumerate(table21.items()):
        # ambient components along the two axes and out of their plane (axes ~orthogonal)
        other = ({"X", "Y", "Z"} - {p, q}).pop()
        truth = {"angle_deg": angle, "ambient_elevation_deg": math.degrees(math.asin(ambient_vec[other] / e)),
                     "ambient_azimuth_deg": math.degrees(math.atan2(ambient_vec[q], ambient_vec[p]))}
        currents = np.array([[s1 * 2.0, s2 * 2.5] for s1 in (1, -1) for s2 in (1, -1)] * 3)
        data = simulate(currents=currents, noise_nt=0.1, seed=20 + n,
                        constants=(constants[p], constants[q]), ambient_nt=e, truth=truth)
        res = solve_orthogonality(**data, noise_nt=0.1)
        assert res.accepted
        assert abs(res.angle_deg - angle) < 0.02  # Table 21 states 0.04-0.05 deg combined


def test_analytic_jacobian_of_the_field_model_matches_central_differences():
    from gausslab.science.orthogonality import _angles_model

    data = simulate(noise_nt=0.0)
    a = data["constants_nt_per_a"][0] * data["currents_a"][:, 0]
    b = data["constants_nt_per_a"][1] * data["currents_a"][:, 1]
    theta = np.radians([89.7, 33.0, -61.0])
    field, jac = _angles_model(theta, a, b, data["ambient_nt"])
    assert_allclose(field, orthogonality_fields(currents_a=data["currents_a"],
                                                constants_nt_per_a=data["constants_nt_per_a"],
                                                ambient_nt=data["ambient_nt"], angle_deg=89.7,
                                                ambient_elevation_deg=33.0, ambient_azimuth_deg=-61.0),
                    rtol=1e-13)
    h = 1e-7
    for j in range(3):
        step = np.eye(3)[j] * h
        central = (_angles_model(theta + step, a, b, data["ambient_nt"])[0]
                   - _angles_model(theta - step, a, b, data["ambient_nt"])[0]) / (2 * h)
        assert_allclose(jac[:, j], central, rtol=1e-6, atol=1e-6 * np.abs(central).max())
