"""The physics model of the virtual lab."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.sim.world import (
    TRUE_CONSTANTS_NT_PER_A,
    Disturbance,
    World,
    ambient_vector_nt,
    axis_directions_from_angles,
)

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


# -- axes and ambient helpers ---------------------------------------------------


def test_axes_built_from_angles_have_those_angles():
    world = World(axis_directions=axis_directions_from_angles(91.15, 89.95, 89.97))
    assert world.axis_angle_deg("X", "Y") == pytest.approx(91.15, abs=1e-9)
    assert world.axis_angle_deg("X", "Z") == pytest.approx(89.95, abs=1e-9)
    assert world.axis_angle_deg("Y", "Z") == pytest.approx(89.97, abs=1e-9)
    assert world.directions["Z"][2] > 0.99  # Z stays (nearly) vertical
    with pytest.raises(ValueError):
        axis_directions_from_angles(10.0, 170.0, 10.0)  # no such triple of axes


def test_ambient_vector_from_magnitude_inclination_declination():
    v = ambient_vector_nt(49_160.0, 67.5, 10.0)
    assert np.linalg.norm(v) == pytest.approx(49_160.0)
    assert math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))) == pytest.approx(67.5)
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(10.0)


def test_new_effects_are_off_by_default():
    world = World()
    assert world.site_noise_nt == 0.0
    assert world.disturbance_rate_per_h == 0.0
    assert world.settling_time_constant_s == 0.0
    assert world.disturbances(T0, T0 + timedelta(days=30)) == []
    # explicit zeros give the very same readings as the defaults
    a = World(seed=9)
    b = World(seed=9, site_noise_nt=0.0, disturbance_rate_per_h=0.0, settling_time_constant_s=0)
    for w in (a, b):
        w.set_current("X", 0.95, at=T0)
    times = [T0 + timedelta(seconds=k) for k in range(20)]
    assert [a.measure_total_field(t) for t in times] == [b.measure_total_field(t) for t in times]


# -- site noise ---------------------------------------------------------------


def test_site_noise_is_an_ar1_process_with_the_configured_std_and_correlation():
    sigma, tau_s, cycle_s = 2.0, 20.0, 3.0
    world = quiet_world(site_noise_nt=sigma, site_noise_correlation_s=tau_s, noise_nt=0.0)
    samples = []
    for k in range(8000):
        t = T0 + timedelta(seconds=cycle_s * k)
        world.measure_total_field(t)
        samples.append(world.ambient_nt(t) - world.ambient_mean_nt)
    x = np.array(samples)
    # ≈ 600 independent samples per component: the std is known to ≈ 3 %
    assert x.std(axis=0) == pytest.approx([sigma] * 3, rel=0.12)
    lag1 = [np.corrcoef(x[:-1, i], x[1:, i])[0, 1] for i in range(3)]
    assert lag1 == pytest.approx([math.exp(-cycle_s / tau_s)] * 3, abs=0.03)
    lag10 = np.mean([np.corrcoef(x[:-10, i], x[10:, i])[0, 1] for i in range(3)])
    assert lag10 == pytest.approx(math.exp(-10 * cycle_s / tau_s), abs=0.07)


# -- disturbance events ---------------------------------------------------------


def test_disturbance_events_are_poisson_with_the_configured_rate():
    rate_per_h, hours = 3.0, 2000
    world = World(seed=21, disturbance_rate_per_h=rate_per_h)
    events = world.disturbances(T0, T0 + timedelta(hours=hours))
    expected = rate_per_h * hours
    assert abs(len(events) - expected) < 4 * math.sqrt(expected)
    starts = [e.start for e in events]
    assert starts == sorted(starts)
    per_hour = np.bincount([int((s - T0) / timedelta(hours=1)) for s in starts], minlength=hours)
    assert per_hour.var() / per_hour.mean() == pytest.approx(1.0, abs=0.15)  # Poisson
    gaps_h = np.diff([(s - T0).total_seconds() / 3600 for s in starts])
    assert gaps_h.mean() == pytest.approx(1 / rate_per_h, rel=0.05)
    assert np.std(gaps_h) / np.mean(gaps_h) == pytest.approx(1.0, abs=0.08)  # exponential


def test_a_disturbance_is_a_smooth_bump_of_the_ambient_vector():
    world = quiet_world(
        disturbance_rate_per_h=0.5, disturbance_amplitude_nt=20.0, disturbance_duration_s=60.0
    )
    events = world.disturbances(T0, T0 + timedelta(hours=200))
    isolated = [
        e
        for prev, e, nxt in zip(events, events[1:], events[2:])
        if e.start - prev.start > timedelta(minutes=2)
        and nxt.start - e.start > timedelta(minutes=2)
    ]
    event = isolated[0]
    assert isinstance(event, Disturbance) and event.duration_s == 60.0
    assert np.linalg.norm(event.peak_nt) == pytest.approx(20.0)

    def offset(seconds: float) -> np.ndarray:
        t = event.start + timedelta(seconds=seconds)
        return world.ambient_nt(t) - world.ambient_mean_nt

    assert_allclose(offset(-1), 0.0, atol=1e-9)
    assert_allclose(offset(30), event.peak_nt, atol=1e-9)
    assert_allclose(offset(15), 0.5 * np.asarray(event.peak_nt), atol=1e-9)
    assert_allclose(offset(61), 0.0, atol=1e-9)
    # the total-field reading shows it (along the field direction)
    unit = world.ambient_mean_nt / np.linalg.norm(world.ambient_mean_nt)
    reading = world.measure_total_field(event.start + timedelta(seconds=30))[0]
    expected = np.linalg.norm(world.ambient_mean_nt) + np.dot(event.peak_nt, unit)
    assert reading == pytest.approx(expected, abs=0.3)


def test_disturbances_do_not_depend_on_who_asks_first():
    day = timedelta(days=1)
    a = World(seed=8, disturbance_rate_per_h=2.0)
    b = World(seed=8, disturbance_rate_per_h=2.0)
    forward = a.disturbances(T0, T0 + 2 * day)
    b.ambient_nt(T0 + 100 * day)  # another thread looks far ahead first
    backward = b.disturbances(T0 + day, T0 + 2 * day)
    backward = b.disturbances(T0, T0 + day) + backward
    assert forward == backward
    assert forward != World(seed=9, disturbance_rate_per_h=2.0).disturbances(T0, T0 + 2 * day)
    # readings too: interleaved queries of other times change nothing
    times = [T0 + timedelta(seconds=3 * k) for k in range(1200)]
    c, d = (World(seed=8, disturbance_rate_per_h=20.0) for _ in range(2))
    readings_c = [c.measure_total_field(t) for t in times]
    readings_d = []
    for k, t in enumerate(times):
        if k % 20 == 0:
            d.disturbances(t - timedelta(hours=3), t + timedelta(hours=3))
            d.ambient_nt(t + timedelta(hours=5))
        readings_d.append(d.measure_total_field(t))
    assert readings_c == readings_d


# -- settling -----------------------------------------------------------------


def test_coil_field_lags_a_current_step_by_one_time_constant():
    tau_s = 0.5
    world = quiet_world(settling_time_constant_s=tau_s)
    world.set_current("X", 0.95, at=T0)
    after_tau = T0 + timedelta(seconds=tau_s)
    # the current itself (what an ammeter sees) steps at once
    assert world.current_a("X", after_tau) == world.currents_a(after_tau)["X"] == 0.95
    assert world.effective_current_a("X", T0 - timedelta(seconds=1)) == 0.0
    assert world.effective_current_a("X", after_tau) == pytest.approx(0.95 * (1 - math.exp(-1)))
    error = world.field_vector_nt(after_tau) - world.field_vector_nt(after_tau, {"X": 0.95})
    step = world.coil_field_nt({"X": 0.95})
    assert_allclose(error, -math.exp(-1) * step, rtol=1e-9, atol=1e-9)


def test_readings_in_the_dead_band_are_off_and_after_it_they_are_not():
    tau_s = 0.5
    world = quiet_world(settling_time_constant_s=tau_s, noise_nt=0.02)
    settled = world.total_field_nt(T0, {"X": 0.95})
    step_nt = float(np.linalg.norm(world.coil_field_nt({"X": 0.95})))  # 44 µT
    world.set_current("X", 0.95, at=T0)
    dead_band_s = world.settling_dead_band_s(step_nt, tolerance_nt=0.01)
    assert dead_band_s == pytest.approx(tau_s * math.log(step_nt / 0.01))
    assert 5.0 < dead_band_s < 10.0
    # 3 s = 6 τ after the switch: e⁻⁶ of the step is missing, ≈ 90 nT in |B|
    early_t = T0 + timedelta(seconds=3)
    early = world.measure_total_field(early_t)[0]
    lagging = world.total_field_nt(early_t, {"X": 0.95 * (1 - math.exp(-6))})
    assert early == pytest.approx(lagging, abs=0.1)
    assert settled - early > 50.0  # thousands of noise sigmas
    late = [
        world.measure_total_field(T0 + timedelta(seconds=dead_band_s + 3 * k))[0] - settled
        for k in range(100)
    ]
    assert abs(np.mean(late)) < 0.01 and np.max(np.abs(late)) < 0.1


def test_settling_follows_a_train_of_quick_switches():
    tau_s = 1.0
    world = quiet_world(settling_time_constant_s=tau_s)
    switches = [(0.0, 0.5), (0.7, -0.3), (2.0, 1.2), (2.1, 0.0), (9.0, 0.8), (60.0, -0.4)]
    for at_s, current in switches:
        world.set_current("Y", current, at=T0 + timedelta(seconds=at_s))

    def expected(t_s: float) -> float:  # brute force over the whole history
        y, previous_s, target = 0.0, 0.0, 0.0
        for at_s, current in switches:
            if at_s > t_s:
                break
            y = target + (y - target) * math.exp(-(at_s - previous_s) / tau_s)
            previous_s, target = at_s, current
        return target + (y - target) * math.exp(-(t_s - previous_s) / tau_s)

    for t_s in (0.3, 0.7, 1.5, 2.05, 2.5, 8.0, 9.5, 30.0, 60.5, 200.0):
        got = world.effective_current_a("Y", T0 + timedelta(seconds=t_s))
        assert got == pytest.approx(expected(t_s), abs=1e-12), t_s
    world.set_current("Y", 0.25)  # for all time: settled at once
    assert world.effective_current_a("Y", T0) == 0.25


def test_no_settling_means_no_dead_band():
    world = quiet_world()
    world.set_current("X", 0.95, at=T0)
    assert world.effective_current_a("X", T0) == 0.95
    assert world.settling_dead_band_s(30_000.0) == 0.0
