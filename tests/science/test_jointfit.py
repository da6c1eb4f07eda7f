"""Joint fit of a tri-axial coil system (SCIENCE.md §3)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.science import jointfit as jf

# Niemegk-like coil system (thesis Table 25 constants) with ~0.01° non-orthogonality.
TRUE_S = np.array([78788.0, 76648.0, 83016.0])
TRUE_ANGLES = np.array([90.012, 89.985, 90.007])
TRUE_AMBIENT = np.array([18400.0, 6700.0, -44700.0])  # |B_E| ≈ 48.8 µT
TRUE_X = np.concatenate([TRUE_S, TRUE_ANGLES, TRUE_AMBIENT])
NOISE_NT = 0.05  # Overhauser noise


def protocol_currents(*, current_a=0.6, repetitions=5, samples_per_step=6):
    """Stepwise protocol: per axis (0, +I, −I), per pair (0 and the 4 polarity combinations)."""
    steps = []
    for axis in range(3):
        for sign in (0, 1, -1):
            c = np.zeros(3)
            c[axis] = sign * current_a
            steps.append(c)
    for p, q in ((0, 1), (0, 2), (1, 2)):
        steps.append(np.zeros(3))
        for sp in (1, -1):
            for sq in (1, -1):
                c = np.zeros(3)
                c[p], c[q] = sp * current_a, sq * current_a
                steps.append(c)
    steps = np.tile(np.array(steps), (repetitions, 1))
    return np.repeat(steps, samples_per_step, axis=0)


CURRENT = protocol_currents()
STEPWISE_START = {"constants_nt_per_a": TRUE_S * (1 + 1e-3), "angles_deg": [90.0, 90.0, 90.0]}


def simulate(rng, *, noise_nt=NOISE_NT, delta=None):
    field, _ = jf.scalar_model(parameters=TRUE_X, current_a=CURRENT, ambient_delta_nt=delta)
    return field + rng.normal(0.0, noise_nt, len(field))


def test_coil_axes_are_unit_vectors_with_the_given_angles():
    angles = np.array([89.3, 91.2, 88.7])
    axes = jf.coil_axes(angles_deg=angles)
    assert_allclose(np.linalg.norm(axes, axis=1), 1.0, rtol=1e-15)
    gram = axes @ axes.T
    assert_allclose([gram[0, 1], gram[0, 2], gram[1, 2]], np.cos(np.radians(angles)), atol=1e-15)
    assert axes[2, 2] > 0  # right-handed convention
    assert_allclose(jf.coil_axes(angles_deg=[90, 90, 90]), np.eye(3), atol=1e-15)


def test_coil_axes_rejects_coplanar_angles():
    with pytest.raises(ValueError, match="non-coplanar"):
        jf.coil_axes(angles_deg=[90.0, 90.0, 0.0])  # e_z would have to be e_y and ⊥ e_y
    with pytest.raises(ValueError, match="shape"):
        jf.coil_axes(angles_deg=[90.0, 90.0])


def test_coil_field_sums_scaled_axes():
    current = np.array([[0.5, -0.25, 0.1], [0.0, 0.0, 0.0]])
    field = jf.coil_field_nt(current_a=current, constants_nt_per_a=TRUE_S, angles_deg=[90, 90, 90])
    assert_allclose(field, current * TRUE_S, atol=1e-9)
    axes = jf.coil_axes(angles_deg=TRUE_ANGLES)
    field = jf.coil_field_nt(current_a=current[0], constants_nt_per_a=TRUE_S, angles_deg=TRUE_ANGLES)
    assert_allclose(field, sum(TRUE_S[i] * current[0, i] * axes[i] for i in range(3)), rtol=1e-14)


@pytest.mark.parametrize("with_delta", [False, True])
def test_analytic_jacobian_matches_finite_differences(with_delta):
    rng = np.random.default_rng(3)
    current = rng.uniform(-0.7, 0.7, (40, 3))
    delta = rng.normal(0.0, 5.0, 40) if with_delta else None
    x = TRUE_X + np.array([0, 0, 0, 0.7, -1.1, 0.4, 0, 0, 0])  # away from 90° to exercise all terms
    _, jac = jf.scalar_model(parameters=x, current_a=current, ambient_delta_nt=delta)
    steps = np.array([1e-3, 1e-3, 1e-3, 1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3])
    numeric = np.empty_like(jac)
    for k, h in enumerate(steps):
        e = np.zeros(9)
        e[k] = h
        fp, _ = jf.scalar_model(parameters=x + e, current_a=current, ambient_delta_nt=delta)
        fm, _ = jf.scalar_model(parameters=x - e, current_a=current, ambient_delta_nt=delta)
        numeric[:, k] = (fp - fm) / (2 * h)
    assert_allclose(jac, numeric, rtol=1e-6, atol=1e-6)


def test_recovers_parameters_from_stepwise_start():
    field = simulate(np.random.default_rng(11))
    res = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=STEPWISE_START)
    assert res.success
    z = (res.parameters - TRUE_X) / res.standard_uncertainty
    assert np.all(np.abs(z) < 4), z
    # Absolute recovery: constants to < 0.5 ppm, angles to < 1e-4 °, ambient to < 0.05 nT.
    assert_allclose(res.constants_nt_per_a, TRUE_S, rtol=5e-7)
    assert_allclose(res.angles_deg, TRUE_ANGLES, atol=1e-4)
    assert_allclose(res.ambient_nt, TRUE_AMBIENT, atol=0.05)
    assert_allclose(res.residual_rms_nt, NOISE_NT, rtol=0.1)
    assert res.dof == len(field) - 9
    assert_allclose(np.diag(res.correlation), 1.0)
    assert_allclose(res.correlation, res.correlation.T)
    assert_allclose(res.ambient_magnitude_nt, np.linalg.norm(TRUE_AMBIENT), atol=0.05)


def test_algebraic_start_reaches_the_same_minimum():
    field = simulate(np.random.default_rng(12))
    a = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=STEPWISE_START)
    b = jf.fit_coil_system(current_a=CURRENT, field_nt=field)
    assert_allclose(b.parameters, a.parameters, rtol=1e-9, atol=1e-9)


def test_start_with_ambient_vector_is_used():
    field = simulate(np.random.default_rng(13))
    start = dict(STEPWISE_START, ambient_nt=TRUE_AMBIENT + 50.0)
    res = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=start)
    assert_allclose(res.ambient_nt, TRUE_AMBIENT, atol=0.05)


def test_known_ambient_drift_is_modelled():
    rng = np.random.default_rng(14)
    drift = np.cumsum(rng.normal(0.0, 0.3, len(CURRENT)))  # random walk, several nT
    drift -= drift.mean()
    field = simulate(rng, delta=drift)
    blind = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=STEPWISE_START)
    informed = jf.fit_coil_system(
        current_a=CURRENT, field_nt=field, start=STEPWISE_START, ambient_delta_nt=drift
    )
    assert blind.residual_rms_nt > 10 * NOISE_NT
    assert_allclose(informed.residual_rms_nt, NOISE_NT, rtol=0.1)
    assert_allclose(informed.angles_deg, TRUE_ANGLES, atol=1e-4)


def test_absolute_sigma_leaves_covariance_unscaled():
    field = simulate(np.random.default_rng(15))
    scaled = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=STEPWISE_START,
                                sigma_nt=1.0)
    absolute = jf.fit_coil_system(current_a=CURRENT, field_nt=field, start=STEPWISE_START,
                                  sigma_nt=1.0, absolute_sigma=True)
    ratio = scaled.covariance[0, 0] / absolute.covariance[0, 0]
    assert_allclose(ratio, np.sum(scaled.residual_nt**2) / scaled.dof, rtol=1e-6)


@pytest.mark.slow
def test_covariance_coverage_over_repeated_simulations():
    """True value inside ±2σ about 95 % of the time (observed rate printed)."""
    rng = np.random.default_rng(2024)
    trials = 300
    inside = np.zeros(9)
    for _ in range(trials):
        res = jf.fit_coil_system(current_a=CURRENT, field_nt=simulate(rng), start=STEPWISE_START)
        inside += np.abs(res.parameters - TRUE_X) <= 2 * res.standard_uncertainty
    rate = inside / trials
    print(f"jointfit ±2σ coverage per parameter: {np.round(rate, 3)}; mean {rate.mean():.3f}")
    assert 0.93 <= rate.mean() <= 0.975
    assert np.all(rate > 0.9)


def test_input_validation():
    field = simulate(np.random.default_rng(16))
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        jf.fit_coil_system(current_a=CURRENT[:, :2], field_nt=field)
    with pytest.raises(ValueError, match="field_nt must have shape"):
        jf.fit_coil_system(current_a=CURRENT, field_nt=field[:-1])
    with pytest.raises(ValueError, match="at least 10"):
        jf.fit_coil_system(current_a=CURRENT[:5], field_nt=field[:5])
    single_axis = CURRENT * (np.count_nonzero(CURRENT, axis=1) <= 1)[:, None]
    with pytest.raises(ValueError, match="pairs of axes"):
        jf.fit_coil_system(current_a=single_axis, field_nt=field)
    with pytest.raises(ValueError, match="absolute_sigma requires"):
        jf.fit_coil_system(current_a=CURRENT, field_nt=field, absolute_sigma=True)
