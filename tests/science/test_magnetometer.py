"""Tri-axial magnetometer calibration (SCIENCE.md §4, thesis ch. 4)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from gausslab.science import jointfit as jf
from gausslab.science import magnetometer as mg

# Sensor resembling thesis Table 26: sensitivities, offsets and Δ1..Δ3.
TRUE_S = np.array([0.9659, 0.9431, 0.9022])
TRUE_O = np.array([-32.5, -37.5, -24.5])
TRUE_DELTA = np.array([0.205, 0.531, 0.104])
# Mount: U ≈ x (E-W coil), V ≈ z (vertical), W ≈ y (N-S), misaligned by a fraction of a degree.
_MOUNT = Rotation.from_euler("xyz", [0.3, -0.2, 0.4], degrees=True).as_matrix() @ np.array(
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
)
TRUE_AXES = mg.non_orthogonality_matrix(delta_deg=TRUE_DELTA) @ _MOUNT.T  # rows, coil frame

COIL_S = np.array([78788.0, 76648.0, 83016.0])  # thesis Table 25
COIL_ANGLES = np.array([90.012, 89.985, 90.007])
AMBIENT = np.array([18400.0, 6700.0, -44700.0])
AMBIENT_HAT = AMBIENT / np.linalg.norm(AMBIENT)
GRADIENT_NT = 3.0
TABLE_24_UT = np.array(
    [[25, -25, 0], [-25, 0, 25], [0, 25, -25], [25, -25, 25], [-25, 25, 0], [-25, 25, -25],
     [0, -25, 25]],
    dtype=float,
)
SENSOR_NOISE_NT = 0.1
REMOTE_NOISE_NT = 0.05


def table_24_currents(*, repetitions=12, samples_per_step=6):
    a = (jf.coil_axes(angles_deg=COIL_ANGLES) * COIL_S[:, None]).T  # columns S_i·e_i
    steps = np.vstack([np.zeros(3), np.linalg.solve(a, 1000 * TABLE_24_UT.T).T])
    return np.repeat(np.tile(steps, (repetitions, 1)), samples_per_step, axis=0)


CURRENT = table_24_currents()


def simulate_coil_run(rng):
    n = len(CURRENT)
    remote = np.linalg.norm(AMBIENT) + np.cumsum(rng.normal(0.0, 0.05, n))  # slow variation
    field = (remote + GRADIENT_NT)[:, None] * AMBIENT_HAT + jf.coil_field_nt(
        current_a=CURRENT, constants_nt_per_a=COIL_S, angles_deg=COIL_ANGLES)
    reading = TRUE_O + TRUE_S * (field @ TRUE_AXES.T) + rng.normal(0, SENSOR_NOISE_NT, (n, 3))
    return reading, remote + rng.normal(0.0, REMOTE_NOISE_NT, n)


def coil_calibration(rng, **kw):
    reading, remote = simulate_coil_run(rng)
    return mg.calibrate_in_coil_system(
        reading_nt=reading, current_a=CURRENT, coil_constants_nt_per_a=COIL_S,
        coil_angles_deg=COIL_ANGLES, ambient_nt=remote, gradient_nt=GRADIENT_NT, **kw)


def simulate_rotation(rng, *, n=300, outliers=0):
    field = Rotation.random(n, random_state=rng).inv().apply(AMBIENT)  # sensor frame = coil frame
    reading = TRUE_O + TRUE_S * (field @ TRUE_AXES.T) + rng.normal(0, SENSOR_NOISE_NT, (n, 3))
    reference = np.linalg.norm(AMBIENT) + rng.normal(0.0, REMOTE_NOISE_NT, n)
    bad = rng.choice(n, outliers, replace=False)
    reference[bad] += rng.uniform(20.0, 100.0, outliers)  # disturbances, e.g. a passing car
    return reading, reference, bad


# --- conventions -------------------------------------------------------------------------


def test_olsen_angles_invert_the_p_matrix_and_are_frame_invariant():
    u = np.array([0.3, -0.7, 1.1])
    p = mg.non_orthogonality_matrix(delta_deg=u)
    assert_allclose(np.linalg.norm(p, axis=1), 1.0, rtol=1e-15)
    assert_allclose(mg.olsen_angles_deg(axes=p), u, atol=1e-12)
    rot = Rotation.from_euler("zyx", [20, -35, 70], degrees=True).as_matrix()
    reflect = np.diag([1.0, -1.0, 1.0])
    assert_allclose(mg.olsen_angles_deg(axes=3.0 * p @ rot.T @ reflect), u, atol=1e-12)


def test_olsen_angles_relate_to_angles_between_axes():
    u = np.array([0.3, -0.7, 1.1])
    angles = mg.axis_angles_deg(axes=mg.non_orthogonality_matrix(delta_deg=u))
    assert_allclose(angles[0], 90.0 + u[0], atol=1e-12)  # ∠(U,V) = 90° + u1
    assert_allclose(angles[1], 90.0 - u[1], atol=1e-12)  # ∠(U,W) = 90° − u2
    assert_allclose(angles[2], 90.0 - u[2], atol=0.01)  # ∠(V,W) ≈ 90° − u3 (first order)


def test_true_sensor_has_table_26_delta():
    assert_allclose(mg.olsen_angles_deg(axes=TRUE_AXES), TRUE_DELTA, atol=1e-12)


# --- coil-system method --------------------------------------------------------------------


def test_coil_method_recovers_sensor_with_known_offsets():
    res = coil_calibration(np.random.default_rng(1), offset_nt=TRUE_O)
    u_s = np.sqrt(res.axis_covariance[:, 1, 1])
    assert np.all(np.abs(res.sensitivity - TRUE_S) < 4 * u_s)
    assert_allclose(res.sensitivity, TRUE_S, rtol=2e-6)
    assert_allclose(res.axes, TRUE_AXES, atol=2e-6)
    u_d = np.sqrt(np.diag(res.delta_covariance))
    assert np.all(np.abs(res.delta_deg - TRUE_DELTA) < 4 * u_d)
    assert_allclose(res.delta_deg, TRUE_DELTA, atol=5e-4)
    assert_allclose(res.axis_angles_deg, mg.axis_angles_deg(axes=TRUE_AXES), atol=5e-4)
    assert_allclose(np.sin(np.radians(res.ambient_angle_deg)), TRUE_AXES @ AMBIENT_HAT, atol=1e-6)
    assert_allclose(res.residual_rms_nt, SENSOR_NOISE_NT, rtol=0.15)
    assert not res.offset_fitted
    assert_allclose(res.offset_nt, TRUE_O)
    assert np.all(res.axis_covariance[:, 0, :] == 0)  # given offsets carry no type-A variance
    # n = (cos α cos β, cos α sin β, sin α)
    a, b = np.radians(res.elevation_deg), np.radians(res.azimuth_deg)
    assert_allclose(np.column_stack([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), np.sin(a)]),
                    res.axes, atol=1e-12)


def test_coil_method_fits_offsets_given_the_ambient_direction():
    res = coil_calibration(np.random.default_rng(2), ambient_unit_vector=AMBIENT_HAT)
    u_o = np.sqrt(res.axis_covariance[:, 0, 0])
    assert res.offset_fitted
    assert np.all(np.abs(res.offset_nt - TRUE_O) < 4 * u_o)
    assert_allclose(res.offset_nt, TRUE_O, atol=0.1)
    assert_allclose(res.delta_deg, TRUE_DELTA, atol=5e-4)


def test_coil_method_input_errors():
    reading, remote = simulate_coil_run(np.random.default_rng(3))
    kw = {"reading_nt": reading, "current_a": CURRENT, "coil_constants_nt_per_a": COIL_S,
          "coil_angles_deg": COIL_ANGLES, "ambient_nt": remote}
    with pytest.raises(ValueError, match="not separable"):
        mg.calibrate_in_coil_system(**kw)
    with pytest.raises(ValueError, match="not both"):
        mg.calibrate_in_coil_system(**kw, offset_nt=TRUE_O, ambient_unit_vector=AMBIENT_HAT)
    only_x = CURRENT * np.array([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="at least 4 independent"):
        mg.calibrate_in_coil_system(**dict(kw, current_a=only_x), offset_nt=TRUE_O)
    with pytest.raises(ValueError, match="ambient_nt must have shape"):
        mg.calibrate_in_coil_system(**dict(kw, ambient_nt=remote[:-1]), offset_nt=TRUE_O)


@pytest.mark.slow
def test_coil_method_coverage():
    rng = np.random.default_rng(77)
    trials = 300
    inside_axis = np.zeros((3, 5))
    inside_delta = np.zeros(3)
    truth = np.column_stack([
        TRUE_O, TRUE_S, np.degrees(np.arcsin(TRUE_AXES @ AMBIENT_HAT)),
        np.degrees(np.arcsin(TRUE_AXES[:, 2])),
        np.degrees(np.arctan2(TRUE_AXES[:, 1], TRUE_AXES[:, 0])),
    ])
    for _ in range(trials):
        res = coil_calibration(rng, ambient_unit_vector=AMBIENT_HAT)
        est = np.column_stack([res.offset_nt, res.sensitivity, res.ambient_angle_deg,
                               res.elevation_deg, res.azimuth_deg])
        sd = np.sqrt(np.diagonal(res.axis_covariance, axis1=1, axis2=2))
        inside_axis += np.abs(est - truth) <= 2 * sd
        inside_delta += np.abs(res.delta_deg - TRUE_DELTA) <= 2 * np.sqrt(
            np.diag(res.delta_covariance))
    rate_axis, rate_delta = inside_axis / trials, inside_delta / trials
    print(f"coil method ±2σ coverage: axis params mean {rate_axis.mean():.3f} "
          f"(min {rate_axis.min():.3f}), delta {np.round(rate_delta, 3)}")
    assert 0.93 <= rate_axis.mean() <= 0.975
    assert np.all(rate_axis > 0.9) and np.all(rate_delta > 0.9)


# --- scalar calibration by rotation ----------------------------------------------------------


def test_rotation_model_jacobian_matches_finite_differences():
    rng = np.random.default_rng(4)
    reading, _, _ = simulate_rotation(rng, n=30)
    x = np.concatenate([TRUE_O, TRUE_S, [0.9, -1.3, 2.1]])
    _, jac = mg.scalar_rotation_model(parameters=x, reading_nt=reading)
    steps = np.array([1e-3] * 3 + [1e-5] * 3 + [1e-5] * 3)
    numeric = np.empty_like(jac)
    for k, h in enumerate(steps):
        e = np.zeros(9)
        e[k] = h
        fp, _ = mg.scalar_rotation_model(parameters=x + e, reading_nt=reading)
        fm, _ = mg.scalar_rotation_model(parameters=x - e, reading_nt=reading)
        numeric[:, k] = (fp - fm) / (2 * h)
    # Per-column scale: the sensitivity columns are ~5e4 nT, so round-off sets the floor.
    assert_allclose(jac / np.abs(jac).max(axis=0), numeric / np.abs(jac).max(axis=0), atol=1e-8)


def test_rotation_method_recovers_sensor():
    reading, reference, _ = simulate_rotation(np.random.default_rng(5))
    res = mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference)
    truth = np.concatenate([TRUE_O, TRUE_S, TRUE_DELTA])
    assert res.success
    assert np.all(np.abs(res.parameters - truth) < 4 * res.standard_uncertainty)
    assert_allclose(res.sensitivity, TRUE_S, rtol=3e-6)
    assert_allclose(res.offset_nt, TRUE_O, atol=0.05)
    assert_allclose(res.delta_deg, TRUE_DELTA, atol=2e-4)
    expected_rms = np.hypot(SENSOR_NOISE_NT, REMOTE_NOISE_NT)  # |B| error ≈ one axis + reference
    assert_allclose(res.residual_rms_nt, expected_rms, rtol=0.15)
    # Applying the calibration returns vectors of the reference magnitude.
    b = res.calibrated_field_nt(reading_nt=reading)
    assert_allclose(np.linalg.norm(b, axis=1), reference, atol=0.6)


def test_rotation_method_downweights_and_reports_outliers():
    reading, reference, bad = simulate_rotation(np.random.default_rng(6), outliers=10)
    robust = mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference)
    plain = mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference,
                                         huber_c=None)
    truth = np.concatenate([TRUE_O, TRUE_S, TRUE_DELTA])
    z_robust = np.abs(robust.parameters - truth) / robust.standard_uncertainty
    z_plain = np.abs(plain.parameters - truth) / robust.standard_uncertainty
    assert np.all(z_robust < 4), z_robust
    assert z_plain.max() > 10  # least squares is pulled by the disturbances
    assert set(bad) <= set(robust.downweighted_index)
    assert np.all(robust.weights[bad] < 0.05)
    assert np.all(plain.weights == 1.0) and plain.downweighted_index.size == 0
    assert_allclose(robust.robust_sigma_nt, np.hypot(SENSOR_NOISE_NT, REMOTE_NOISE_NT), rtol=0.2)


@pytest.mark.slow
def test_rotation_method_coverage():
    rng = np.random.default_rng(99)
    truth = np.concatenate([TRUE_O, TRUE_S, TRUE_DELTA])
    trials = 200
    inside = np.zeros(9)
    for _ in range(trials):
        reading, reference, _ = simulate_rotation(rng, n=200)
        res = mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference)
        inside += np.abs(res.parameters - truth) <= 2 * res.standard_uncertainty
    rate = inside / trials
    print(f"rotation method (Huber) ±2σ coverage: {np.round(rate, 3)}; mean {rate.mean():.3f}")
    assert 0.92 <= rate.mean() <= 0.98
    assert np.all(rate > 0.88)


def test_both_methods_agree_on_the_same_sensor():
    rng = np.random.default_rng(8)
    coil = coil_calibration(rng, offset_nt=TRUE_O)
    reading, reference, _ = simulate_rotation(rng)
    rot = mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference)
    u = np.sqrt(np.diag(coil.delta_covariance) + rot.standard_uncertainty[6:] ** 2)
    assert np.all(np.abs(coil.delta_deg - rot.delta_deg) < 4 * u)
    u_s = np.sqrt(coil.axis_covariance[:, 1, 1] + rot.standard_uncertainty[3:6] ** 2)
    assert np.all(np.abs(coil.sensitivity - rot.sensitivity) < 4 * u_s)
    assert_allclose(rot.axis_angles_deg, coil.axis_angles_deg, atol=1e-3)


def test_rotation_method_input_errors():
    reading, reference, _ = simulate_rotation(np.random.default_rng(9), n=50)
    with pytest.raises(ValueError, match="reference_nt must have shape"):
        mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference[:-1])
    with pytest.raises(ValueError, match="at least 12"):
        mg.calibrate_scalar_rotation(reading_nt=reading[:8], reference_nt=reference[:8])
    one_plane = np.column_stack([reading[:, 0], reading[:, 1], np.full(50, 3.0)])
    with pytest.raises(ValueError, match="more orientations"):
        mg.calibrate_scalar_rotation(reading_nt=one_plane, reference_nt=reference)
    with pytest.raises(ValueError, match="huber_c"):
        mg.calibrate_scalar_rotation(reading_nt=reading, reference_nt=reference, huber_c=0.0)
