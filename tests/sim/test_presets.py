"""The thesis's coil systems as World presets (thesis 3.5, Tables 9-23)."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from gausslab.sim.presets import PRESETS, get_preset, world_for
from gausslab.sim.world import World

T0 = datetime(2026, 3, 1, tzinfo=UTC)

# (preset, axis, thesis value): the numbers as printed in the thesis
TRUE_CONSTANTS = [
    ("ptb", {"X": 46498.16, "Y": 48143.03, "Z": 49848.24}),  # Table 14, OVH
    ("niemegk", {"X": 8506.3, "Y": 8132.2, "Z": 5499.1}),  # Table 20
    ("pruhonice", {"X": 56929.0, "Y": 19311.0, "Z": 37121.0}),  # Table 10 (H, h, Z)
]
APPROX_CONSTANTS = [
    ("ptb", {"X": 46500.0, "Y": 48000.0, "Z": 49700.0}),  # Table 12
    ("niemegk", {"X": 8500.0, "Y": 8200.0, "Z": 5500.0}),  # Table 19
    ("pruhonice", {"X": 57000.0, "Y": 19000.0, "Z": 37000.0}),  # Table 9
]
ANGLES = [
    ("ptb", {"XY": 90.0067, "XZ": 89.9813, "YZ": 89.9963}),  # Table 18
    ("niemegk", {"XY": 89.91, "XZ": 89.98, "YZ": 89.92}),  # Table 21
    ("pruhonice", {"XY": 91.15, "XZ": 89.95, "YZ": 89.97}),  # Table 11 / Table 7
]
# |B_E| and inclination: PTB from the text of 3.5; the others from the
# horizontal / vertical components of Tables 19 and 9
AMBIENT = [
    ("ptb", 49_160.0, 67.5),
    ("niemegk", math.hypot(18_900, 45_300), math.degrees(math.atan2(45_300, 18_900))),
    ("pruhonice", math.hypot(20_300, 44_100), math.degrees(math.atan2(44_100, 20_300))),
]
HALF_RANGE_NT = {"pruhonice": 5.0, "ptb": 2.0, "niemegk": 0.1}  # 3.5: ±5, ±2, 0.1 nT


@pytest.mark.parametrize(("name", "constants"), TRUE_CONSTANTS)
def test_true_constants_are_the_thesis_results(name, constants):
    assert world_for(name, seed=0).constants_nt_per_a == constants


@pytest.mark.parametrize(("name", "constants"), APPROX_CONSTANTS)
def test_stored_constants_are_the_approximate_tables(name, constants):
    preset = get_preset(name)
    assert dict(preset.approx_constants_nt_per_a) == constants
    for axis, approx in constants.items():  # approximate, but within 2 %
        assert approx == pytest.approx(preset.true_constants_nt_per_a[axis], rel=0.02)


@pytest.mark.parametrize(("name", "angles"), ANGLES)
def test_axis_angles_are_the_thesis_results(name, angles):
    world = world_for(name, seed=0)
    for pair, angle_deg in angles.items():
        assert world.axis_angle_deg(pair[0], pair[1]) == pytest.approx(angle_deg, abs=1e-9)


@pytest.mark.parametrize(("name", "magnitude_nt", "inclination_deg"), AMBIENT)
def test_ambient_field_is_the_sites(name, magnitude_nt, inclination_deg):
    ambient = world_for(name, seed=0).ambient_mean_nt
    assert np.linalg.norm(ambient) == pytest.approx(magnitude_nt, abs=1e-6)
    horizontal = math.hypot(ambient[0], ambient[1])
    assert math.degrees(math.atan2(ambient[2], horizontal)) == pytest.approx(inclination_deg)
    assert ambient[1] == pytest.approx(0.0, abs=1e-9)  # E-W component 0 in all three tables


def test_ptb_table_components_and_fields_are_reproduced():
    ambient = np.array(get_preset("ptb").ambient_nt)
    # Table 12 components 18 800 / 0 / 45 400 nT vs text 49 160 nT at 67.5°
    np.testing.assert_allclose(ambient, [18_800, 0, 45_400], atol=25)
    world = world_for("ptb", seed=0)
    # Table 13 (single axes) and Tables 15-16 (pairs), fields in µT rounded to 10 nT
    cases = [
        ({"X": 0.95}, 77.65),
        ({"X": -0.95}, 52.02),
        ({"Y": 0.95}, 67.02),
        ({"Y": -0.95}, 67.02),
        ({"Z": 1.0}, 96.96),
        ({"Z": -0.2}, 40.17),
        ({"X": -0.96, "Y": 1.2}, 77.80),
        ({"X": -0.95, "Y": 1.3}, 81.27),
        ({"X": 0.8, "Y": 1.3}, 95.41),
        ({"X": 0.9, "Y": -1.5}, 104.58),
        ({"X": -1.75, "Z": -0.9}, 62.71),
        ({"X": 1.2, "Z": -0.8}, 74.98),
        ({"X": -1.4, "Z": 0.8}, 96.99),
        ({"X": 1.2, "Z": 0.6}, 106.07),
    ]
    for currents, field_ut in cases:
        field_nt = world.total_field_nt(T0.replace(hour=17), currents)  # diurnal ≈ 0 at 17:00
        assert field_nt == pytest.approx(1000 * field_ut, rel=3e-3), currents


def test_lab_facing_description():
    pruhonice = get_preset("pruhonice")
    assert pruhonice.axis_orientations == {"H": "North-South", "h": "East-West", "Z": "Vertical"}
    assert "Braunbek" in pruhonice.coil_type and "Helmholtz" in get_preset("niemegk").coil_type
    assert get_preset("ptb").resistances_ohm == {"X": 13.32, "Y": 13.42, "Z": 12.49}
    assert get_preset("niemegk").inductances_h == {"X": 5.5e-3, "Y": 5.8e-3, "Z": 8.5e-3}
    assert get_preset("PTB") is PRESETS["ptb"]
    with pytest.raises(ValueError, match="unknown preset"):
        get_preset("tihany")


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_applied_currents_are_allowed_and_in_the_magnetometer_range(name):
    preset = get_preset(name)
    world = world_for(name, seed=0, diurnal_amplitude_nt=0.0)
    for axis, currents in preset.applied_currents_a.items():  # Tables 13 and 5
        for current in currents:
            assert abs(current) <= preset.max_current_a
            assert 20_000 < world.total_field_nt(T0, {axis: current}) < 120_000
    # a quarter of the limit on any axis, either polarity, is always measurable
    for axis in "XYZ":
        for current in (preset.max_current_a / 4, -preset.max_current_a / 4):
            assert 20_000 < world.total_field_nt(T0, {axis: current}) < 120_000


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_five_minute_peak_to_peak_is_the_sites_level(name):
    # 96 windows of 5 min of 3 s readings spread over a day, all effects on;
    # the median is known to ≈ 3 %, so 12 % can fail only if the model is off.
    world = world_for(name, seed=5)
    peak_to_peak = []
    for k in range(96):
        start = T0 + timedelta(minutes=15 * k)
        record = [
            world.measure_total_field(start + timedelta(seconds=3 * i))[0] for i in range(100)
        ]
        peak_to_peak.append(np.ptp(record))
    level_nt = 2 * HALF_RANGE_NT[name]
    assert get_preset(name).ambient_peak_to_peak_nt == level_nt
    assert np.median(peak_to_peak) == pytest.approx(level_nt, rel=0.12)


def test_site_levels_are_ordered_like_the_thesis():
    sigma = {name: get_preset(name).site_noise_nt for name in PRESETS}
    assert sigma["pruhonice"] > sigma["ptb"] > sigma["niemegk"] > 0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_switch_on_settling_with_a_dead_band_inside_a_20_s_step(name):
    preset = get_preset(name)
    world = world_for(name, seed=0)
    largest_step_nt = max(preset.true_constants_nt_per_a.values()) * preset.max_current_a
    dead_band_s = world.settling_dead_band_s(largest_step_nt, tolerance_nt=0.01)
    # Table 8: 20 s steps and ≥ 5 readings at 3 s: the dead band leaves ≥ 4 of them
    assert 1.0 < dead_band_s <= 8.0
    assert world.disturbance_rate_per_h > 0 and world.site_noise_nt > 0


def test_preset_worlds_are_deterministic_for_a_seed():
    def record(seed: int) -> list[tuple[float, int]]:
        world = world_for("pruhonice", seed=seed, disturbance_rate_per_h=30.0)
        readings = []
        for k in range(200):
            if k % 10 == 0:
                world.set_current("X", 0.5 * (-1) ** (k // 10), at=T0 + timedelta(seconds=3 * k))
            readings.append(world.measure_total_field(T0 + timedelta(seconds=3 * k + 1)))
        return readings

    assert record(3) == record(3)
    assert record(3) != record(4)


def test_overrides_replace_preset_values():
    world = world_for("ptb", seed=2, disturbance_rate_per_h=0.0, noise_nt=0.1)
    assert isinstance(world, World)
    assert world.disturbance_rate_per_h == 0.0 and world.noise_nt == 0.1
    assert world.settling_time_constant_s == get_preset("ptb").settling_time_constant_s
    with pytest.raises(TypeError):
        world_for("ptb", seed=2, no_such_option=1)
