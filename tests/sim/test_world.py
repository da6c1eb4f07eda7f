"""The physics model of the virtual lab."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.sim.world import TRUE_CONSTANTS_NT_PER_A, World

T0 = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)


def quiet_world(**kwargs) -> World:
    """No drift, no diurnal variation, no current noise: only magnetometer noise."""
    options = {
        "seed": 3,
        "drift_nt_per_sqrt_s": 0.0,
        "diurnal_amplitude_nt": 0.0,
        "current_noise_a": 0.0,
    }
    return World(**(options | kwargs))


@pytest.mark.parametrize(
    ("axis", "current_a", "table13_nt"),
    [
        ("X", 0.95, 77650),
        ("X", -0.95, 52020),
        ("Y", 0.95, 67020),
        ("Y", -0.95, 67020),
        ("Z", 1.0, 96960),
        ("Z", -0.2, 40170),
    ],
)
def test_fields_reproduce_thesis_table_13(axis, current_a, table13_nt):
    # Table 13 is rounded to 10 nT and reproduces Table 14 only to ~0.5 % (SCIENCE §1).
    field = quiet_world().total_field_nt(T0, {axis: current_a})
    assert field == pytest.approx(table13_nt, rel=3e-3)


def test_ambient_is_about_49_microtesla():
    ambient = quiet_world().ambient_nt(T0)
    assert np.linalg.norm(ambient) == pytest.approx(49_133, abs=5)
    assert np.hypot(ambient[0], ambient[1]) == pytest.approx(18_800, abs=50)
    assert ambient[2] == pytest.approx(45_400, abs=50)


def test_axes_are_slightly_non_orthogonal():
    world = World()
    assert world.axis_angle_deg("X", "Y") == pytest.approx(89.988, abs=1e-9)
    assert world.axis_angle_deg("X", "Z") == pytest.approx(89.992, abs=1e-6)
    assert world.axis_angle_deg("Y", "Z") == pytest.approx(90.005, abs=1e-4)


def test_readings_are_quantised_with_the_configured_noise():
    world = quiet_world(noise_nt=0.05)
    world.set_current("X", 0.95)
    expected = world.total_field_nt(T0)
    fields = np.array(
        [world.measure_total_field(T0 + timedelta(seconds=3 * k))[0] for k in range(2000)]
    )
    assert_allclose(fields * 100, np.round(fields * 100), atol=1e-6)
    assert fields.mean() == pytest.approx(expected, abs=0.005)
    assert fields.std() == pytest.approx(math.sqrt(0.05**2 + 0.01**2 / 12), rel=0.1)


def test_coil_constant_recovered_by_the_closed_form():
    # SCIENCE §1 eq. 20 with I1 = +I, I2 = -I on noise-free fields of the model.
    world = World(seed=1, noise_nt=0.0, current_noise_a=0.0, drift_nt_per_sqrt_s=0.0)
    for axis, true_constant in TRUE_CONSTANTS_NT_PER_A.items():
        i1, i2 = 0.95, -0.95
        b_e = world.total_field_nt(T0, {})
        b1, b2 = world.total_field_nt(T0, {axis: i1}), world.total_field_nt(T0, {axis: i2})
        s2 = (i1 * b2**2 - i2 * b1**2 - (i1 - i2) * b_e**2) / (i1 * i2 * (i2 - i1))
        assert math.sqrt(s2) == pytest.approx(true_constant, rel=1e-12)


def test_a_reading_shows_the_currents_in_effect_at_its_own_time():
    # However late an emulator thread computes a reading, a current switched
    # after the reading's timestamp does not leak into it.
    world = quiet_world()
    world.set_current("X", 0.95, at=T0)
    assert world.current_a("X", T0 - timedelta(seconds=1)) == 0.0
    assert world.current_a("X") == world.current_a("X", T0) == 0.95
    assert world.measure_total_field(T0 - timedelta(seconds=3))[0] == pytest.approx(49_133.2, abs=1)
    assert world.measure_total_field(T0 + timedelta(seconds=3))[0] == pytest.approx(77_634.7, abs=1)
    world.set_current("X", 0.0)  # for all time
    assert world.current_a("X", T0 + timedelta(seconds=3)) == 0.0


def test_same_seed_same_readings_other_seed_different():
    def record(seed: int) -> list[float]:
        world = World(seed=seed)
        world.set_current("Y", -0.95)
        return [world.measure_total_field(T0 + timedelta(seconds=3 * k))[0] for k in range(50)]

    assert record(11) == record(11)
    assert record(11) != record(12)


def test_ammeter_noise_does_not_disturb_the_magnetometer_stream():
    a, b = World(seed=5), World(seed=5)
    b.sample_current_a("X")  # an extra MEAS:CURR? on one world only
    times = [T0 + timedelta(seconds=3 * k) for k in range(10)]
    assert [a.measure_total_field(t) for t in times] == [b.measure_total_field(t) for t in times]


def test_random_walk_drift_grows_like_the_square_root_of_time():
    # 200 independent worlds, 1 h of walk each: ambient change ~ N(0, drift²·t) per component.
    drift = 0.05
    changes = []
    for seed in range(200):
        world = World(seed=seed, drift_nt_per_sqrt_s=drift, diurnal_amplitude_nt=0.0)
        world.measure_total_field(T0)
        world.measure_total_field(T0 + timedelta(hours=1))
        changes.append(world.ambient_nt(T0) - world.ambient_mean_nt)
    assert np.std(changes) == pytest.approx(drift * math.sqrt(3600), rel=0.1)


def test_diurnal_variation_peaks_near_eleven_utc():
    world = World(seed=0, diurnal_amplitude_nt=10.0)
    deviation = lambda t: np.linalg.norm(world.ambient_nt(t) - world.ambient_mean_nt)
    assert deviation(datetime(2026, 3, 1, 11, tzinfo=UTC)) == pytest.approx(10.0)
    assert deviation(datetime(2026, 3, 1, 17, tzinfo=UTC)) == pytest.approx(0.0, abs=1e-9)


def test_out_of_range_field_has_no_signal():
    world = quiet_world()
    world.set_current("Z", -2.0)  # |B| ≈ 60 µT: in range
    assert world.measure_total_field(T0)[1] == 99
    world.set_current("Z", -0.91)  # vertical component cancelled: ≈ 18.8 µT, below 20 µT
    assert world.measure_total_field(T0 + timedelta(seconds=3)) == (0.0, 0)
    world.set_current("Z", 1.6)  # ≈ 126 µT, above 120 µT
    assert world.measure_total_field(T0 + timedelta(seconds=6)) == (0.0, 0)


def test_high_gradient_lowers_the_quality():
    world = quiet_world(gradient_nt_per_m=20_000.0)
    assert world.measure_total_field(T0)[1] == 40


def test_output_current_and_ammeter():
    world = World(seed=2, current_noise_a=1e-6)
    world.set_current("X", 0.95)
    assert world.current_a("X") == 0.95
    samples = [world.sample_current_a("X") for _ in range(500)]
    assert np.mean(samples) == pytest.approx(0.95, abs=2e-7)
    assert np.std(samples) == pytest.approx(1e-6, rel=0.15)
