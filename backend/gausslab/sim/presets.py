"""The thesis's three coil systems as presets of the virtual lab's :class:`World`.

- ``"ptb"``: the Braunbek system of PTB Braunschweig (thesis 3.5, Tables 12-18);
- ``"niemegk"``: the Helmholtz system of the GFZ Niemegk observatory (Tables 19-23);
- ``"pruhonice"``: the square Braunbek system in Pruhonice (Tables 5, 7, 9-11).

Each preset holds what a lab would know (names, orientations, the approximate
constants of the "preliminary/approximate parameters" tables, resistances, a
current limit) and what the simulation treats as the truth (the thesis's
calibration results: constants, inter-axis angles, the site's ambient field and
its 5-minute noise level). Numbers the thesis does not give (settling time,
disturbance rate and size, drift, correlation time, Niemegk/Pruhonice current
limits) are marked "assumption" where they are set.

Site noise level: the thesis takes the peak-to-peak of a 5-minute zero-current
record and quotes it as "±5 nT" (Pruhonice), "±2 nT" (PTB) and, for Niemegk,
"the uncertainty of the magnetic field measurement was established as 0.1 nT";
it uses the number as a rectangular half-width (Table 5: u = 5/√3 nT for the
"±5 nT"). ``ambient_half_range_nt`` keeps that number; the simulated median
5-minute peak-to-peak is twice it (10, 4 and 0.2 nT).

    world = world_for("ptb", seed=1)                     # the PTB lab
    world = world_for("niemegk", seed=1, noise_nt=0.05)  # with an override
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq

from gausslab.sim.world import (
    DIURNAL_DIRECTION,
    World,
    ambient_vector_nt,
    axis_directions_from_angles,
)

#: the window and cycle of the thesis's noise survey (SCIENCE §5; GSM-19 at 3 s, thesis 3.4)
SURVEY_WINDOW_S = 300.0
SURVEY_CYCLE_S = 3.0

#: GSM-19 sensitivity 0.022 nT @ 1 Hz (thesis 3.5, PTB equipment list); the same
#: magnetometer was used at all three sites (3.5).
GSM19_NOISE_NT = 0.022


@dataclass(frozen=True, eq=False)
class CoilSystemPreset:
    """One of the thesis's coil systems and its site.

    Axis keys are always the world's ``"X"``, ``"Y"``, ``"Z"``; ``axis_names``
    gives the lab's own names (Pruhonice: H, h, Z). Angle keys are ``"XY"``,
    ``"XZ"``, ``"YZ"``. Units as the field names say; inductances in H.
    """

    name: str
    title: str
    site: str
    coil_type: str
    axis_names: Mapping[str, str]
    orientations: Mapping[str, str]
    #: what the lab has stored before calibrating (the thesis's approximate table)
    approx_constants_nt_per_a: Mapping[str, float]
    #: the simulation's truth: the thesis's scalar (OVH) calibration result
    true_constants_nt_per_a: Mapping[str, float]
    true_axis_angles_deg: Mapping[str, float]
    #: software current limit per source
    max_current_a: float
    ambient_magnitude_nt: float
    ambient_inclination_deg: float
    #: declination in the coil frame: from coil X towards coil Y
    ambient_declination_deg: float
    #: the thesis's "±x nT" 5-minute level (half the peak-to-peak)
    ambient_half_range_nt: float
    resistances_ohm: Mapping[str, float] | None = None
    inductances_h: Mapping[str, float] | None = None
    #: an independent calibration of the same system, for comparison (None: none)
    reference_constants_nt_per_a: Mapping[str, float] | None = None
    reference_axis_angles_deg: Mapping[str, float] | None = None
    reference_method: str = ""
    #: single-axis currents the thesis applied for the coil constants (A), where listed
    applied_currents_a: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    # -- simulation parameters (mostly assumptions, see each preset) --
    magnetometer_noise_nt: float = GSM19_NOISE_NT
    drift_nt_per_sqrt_s: float = 0.02
    diurnal_amplitude_nt: float = 10.0
    site_noise_correlation_s: float = 20.0
    disturbance_rate_per_h: float = 0.0
    disturbance_amplitude_nt: float = 0.0
    disturbance_duration_s: float = 60.0
    settling_time_constant_s: float = 0.0
    current_noise_a: float = 1e-6
    sources: str = ""

    @property
    def axis_orientations(self) -> dict[str, str]:
        """Lab axis name -> orientation, e.g. {"H": "North-South", ...}."""
        return {self.axis_names[a]: self.orientations[a] for a in ("X", "Y", "Z")}

    @property
    def ambient_nt(self) -> tuple[float, float, float]:
        """Mean ambient vector in the coil frame in nT (z down)."""
        v = ambient_vector_nt(
            self.ambient_magnitude_nt, self.ambient_inclination_deg, self.ambient_declination_deg
        )
        return (float(v[0]), float(v[1]), float(v[2]))

    @property
    def ambient_peak_to_peak_nt(self) -> float:
        """Median 5-minute peak-to-peak of the zero-current record, nT."""
        return 2.0 * self.ambient_half_range_nt

    def axis_directions(self) -> dict[str, np.ndarray]:
        """True unit axes in the coil frame, built from ``true_axis_angles_deg``."""
        angles = self.true_axis_angles_deg
        return axis_directions_from_angles(angles["XY"], angles["XZ"], angles["YZ"])

    @property
    def site_noise_nt(self) -> float:
        """Standard deviation in nT of the world's coloured site noise that makes the
        median 5-minute peak-to-peak equal :attr:`ambient_peak_to_peak_nt`."""
        key = (
            self.ambient_half_range_nt,
            self.magnetometer_noise_nt,
            self.drift_nt_per_sqrt_s,
            self.diurnal_amplitude_nt,
            self.site_noise_correlation_s,
            self.ambient_nt,
        )
        if key not in _SITE_NOISE_CACHE:
            _SITE_NOISE_CACHE[key] = site_noise_for_peak_to_peak(self)
        return _SITE_NOISE_CACHE[key]

    def world_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`World` for this preset (without ``seed``)."""
        return {
            "constants_nt_per_a": dict(self.true_constants_nt_per_a),
            "axis_directions": self.axis_directions(),
            "ambient_nt": self.ambient_nt,
            "noise_nt": self.magnetometer_noise_nt,
            "drift_nt_per_sqrt_s": self.drift_nt_per_sqrt_s,
            "diurnal_amplitude_nt": self.diurnal_amplitude_nt,
            "current_noise_a": self.current_noise_a,
            "gradient_nt_per_m": 0.0,
            "site_noise_nt": self.site_noise_nt,
            "site_noise_correlation_s": self.site_noise_correlation_s,
            "disturbance_rate_per_h": self.disturbance_rate_per_h,
            "disturbance_amplitude_nt": self.disturbance_amplitude_nt,
            "disturbance_duration_s": self.disturbance_duration_s,
            "settling_time_constant_s": self.settling_time_constant_s,
        }


_SITE_NOISE_CACHE: dict[tuple[Any, ...], float] = {}


def site_noise_for_peak_to_peak(
    preset: CoilSystemPreset,
    *,
    window_s: float = SURVEY_WINDOW_S,
    cycle_s: float = SURVEY_CYCLE_S,
    windows: int = 5000,
) -> float:
    """Site-noise standard deviation (nT) for which the median peak-to-peak of
    ``window_s`` of zero-current readings every ``cycle_s`` is the preset's level.

    A fixed-seed Monte Carlo of the world's zero-current record projected on the
    field direction: white magnetometer noise, 0.01 nT quantisation, the random
    walk, the diurnal trend at a random time of day and the Ornstein–Uhlenbeck
    site noise, solved for its σ by Brent's method (common random numbers, so the
    median is monotonic in σ). Disturbance events are not included: the level
    is that of undisturbed windows. 0 if the other terms alone reach the level.
    """
    rng = np.random.default_rng(20_100_906)
    n = round(window_s / cycle_s)
    times_s = cycle_s * np.arange(n)
    white = preset.magnetometer_noise_nt * rng.normal(size=(windows, n))
    walk = np.cumsum(
        preset.drift_nt_per_sqrt_s * math.sqrt(cycle_s) * rng.normal(size=(windows, n)), axis=1
    )
    walk -= walk[:, :1]
    ambient = np.asarray(preset.ambient_nt) / preset.ambient_magnitude_nt
    diurnal = np.asarray(DIURNAL_DIRECTION) / np.linalg.norm(DIURNAL_DIRECTION)
    slope = preset.diurnal_amplitude_nt * abs(float(diurnal @ ambient)) * 2 * math.pi / 86400
    trend = slope * np.sin(rng.uniform(0, 2 * math.pi, size=(windows, 1))) * times_s
    offset = rng.uniform(0, 0.01, size=(windows, 1))
    keep = math.exp(-cycle_s / preset.site_noise_correlation_s)
    site = np.empty((windows, n))
    site[:, 0] = rng.normal(size=windows)
    fresh = math.sqrt(1 - keep * keep) * rng.normal(size=(windows, n))
    for k in range(1, n):
        site[:, k] = keep * site[:, k - 1] + fresh[:, k]
    base = white + walk + trend + offset

    target = preset.ambient_peak_to_peak_nt

    def excess(sigma: float) -> float:
        record = np.round((base + sigma * site) * 100) / 100
        return float(np.median(np.ptp(record, axis=1))) - target

    if excess(0.0) >= 0.0:
        return 0.0
    return float(brentq(excess, 0.0, target, xtol=1e-4 * target))


_NSV = {"X": "North-South", "Y": "East-West", "Z": "Vertical"}

PTB = CoilSystemPreset(
    name="ptb",
    title="PTB Braunschweig Braunbek coil system",
    site="PTB Braunschweig (non-magnetic facility away from the city)",
    coil_type="Braunbek (three-metre coils)",  # thesis 3.5, Fig. 18
    axis_names={"X": "X", "Y": "Y", "Z": "Z"},
    orientations=_NSV,  # Table 12
    # Table 12 "(approx.) Coil constant": 46.5, 48, 49.7 µT/A
    approx_constants_nt_per_a={"X": 46_500.0, "Y": 48_000.0, "Z": 49_700.0},
    # Table 14 "Constant OVH (nT/A)"
    true_constants_nt_per_a={"X": 46_498.16, "Y": 48_143.03, "Z": 49_848.24},
    # Table 18: X-Y 90.0067°, X-Z 89.9813°, Y-Z 89.9963°
    true_axis_angles_deg={"XY": 90.0067, "XZ": 89.9813, "YZ": 89.9963},
    # 3.5 equipment: ADCMT 6243 "set in current mode in the 2 A range"; the
    # largest current applied is 1.75 A (Table 16)
    max_current_a=2.0,
    # 3.5 text before Table 12: |B_E| = 49 160 nT, inclination 67.5°; Table 12
    # gives the components 18 800 / 0 / 45 400 nT (E-W 0: declination 0 in the
    # coil frame); Table 13's fields are reproduced to < 0.2 %
    ambient_magnitude_nt=49_160.0,
    ambient_inclination_deg=67.5,
    ambient_declination_deg=0.0,
    ambient_half_range_nt=2.0,  # 3.5: "short-term magnetic field disturbance ... ±2nT", Fig. 19
    resistances_ohm={"X": 13.32, "Y": 13.42, "Z": 12.49},  # Table 12
    # Table 14 "Constant NMR (nT/A)" (PTB's proton/NMR method)
    reference_constants_nt_per_a={"X": 46_499.14, "Y": 48_143.59, "Z": 49_848.21},
    reference_method="PTB NMR with field cancellation (Table 14)",
    applied_currents_a={"X": (0.95, -0.95), "Y": (0.95, -0.95), "Z": (1.0, -0.2)},  # Table 13
    # assumptions (not in the thesis): World's default drift and diurnal
    # amplitude (3.5 only says the variation depends on the time of day, Figs
    # 19-21); rare, small events ("away from the city"); a 0.3 s eddy-current lag
    # (a 50 µT step is ≈ 2 nT off 3 s after the switch, settled after ≈ 5 s)
    drift_nt_per_sqrt_s=0.02,
    diurnal_amplitude_nt=10.0,
    site_noise_correlation_s=20.0,
    disturbance_rate_per_h=0.5,
    disturbance_amplitude_nt=5.0,
    disturbance_duration_s=60.0,
    settling_time_constant_s=0.3,
    sources="thesis 3.5: Tables 12, 13, 14, 18; text on ambient field and noise (Fig. 19)",
)

NIEMEGK = CoilSystemPreset(
    name="niemegk",
    title="GFZ Niemegk observatory Helmholtz coil system",
    site="GFZ Niemegk geomagnetic observatory",
    coil_type="Helmholtz (three-dimensional, largest coil ≈ 3 m diameter)",  # 3.5, Fig. 27
    axis_names={"X": "X", "Y": "Y", "Z": "Z"},
    orientations=_NSV,  # Table 19
    # Table 19 "(roughly) Coil constant": 8.5, 8.2, 5.5 µT/A
    approx_constants_nt_per_a={"X": 8_500.0, "Y": 8_200.0, "Z": 5_500.0},
    # Table 20 "Constant OVH (nT/A)"
    true_constants_nt_per_a={"X": 8_506.3, "Y": 8_132.2, "Z": 5_499.1},
    # Table 21: X-Y 89.91°, X-Z 89.98°, Y-Z 89.92°
    true_axis_angles_deg={"XY": 89.91, "XZ": 89.98, "YZ": 89.92},
    # assumption: the thesis gives no limit, only that "a high current could not
    # be applied ... because of the small cross-section of the wire" (3.5);
    # 0.5 A gives ≤ 4.3 µT (≈ 9 % of |B_E|) at ≤ 21 W per coil
    max_current_a=0.5,
    # Table 19 "Earth's magnetic field": 18 900 / 0 / 45 300 nT
    # -> |B_E| = 49 084.6 nT, inclination 67.35°, declination 0 in the coil frame
    ambient_magnitude_nt=math.hypot(18_900.0, 45_300.0),
    ambient_inclination_deg=math.degrees(math.atan2(45_300.0, 18_900.0)),
    ambient_declination_deg=0.0,
    # 3.5 after Table 19: "the uncertainty of the magnetic field measurement was
    # established as 0.1 nT" (Figs 28-29), read as ±0.1 nT like Pruhonice's ±5 nT
    ambient_half_range_nt=0.1,
    resistances_ohm={"X": 54.2, "Y": 57.5, "Z": 82.5},  # Table 19
    inductances_h={"X": 5.5e-3, "Y": 5.8e-3, "Z": 8.5e-3},  # Table 19
    # Tables 22 and 23: the observatory's own calibration (Cs magnetometer, theodolite)
    reference_constants_nt_per_a={"X": 8_508.0, "Y": 8_132.0, "Z": 5_498.0},
    reference_axis_angles_deg={"XY": 89.92},
    reference_method="GFZ Niemegk: scalar Cs (Table 22), theodolite AC null (Table 23)",
    # assumptions: a quiet observatory (slow drift 0.002 nT/√s, rare 0.5 nT
    # events); World's default diurnal amplitude; L/R = 0.1 ms (Table 19), so the
    # 0.3 s lag stands for eddy currents in the surroundings
    drift_nt_per_sqrt_s=0.002,
    diurnal_amplitude_nt=10.0,
    site_noise_correlation_s=20.0,
    disturbance_rate_per_h=0.1,
    disturbance_amplitude_nt=0.5,
    disturbance_duration_s=60.0,
    settling_time_constant_s=0.3,
    sources="thesis 3.5: Tables 19-23; text on the field variation (Figs 28-29)",
)

PRUHONICE = CoilSystemPreset(
    name="pruhonice",
    title="Pruhonice square Braunbek coil system",
    site="Pruhonice (near the city; natural and industrial noise)",
    # 3.5: Fig. 14 "The Braunbek squared coil system in Pruhonice"; H has 4
    # sections, the vertical coil 3, h 2
    coil_type="Braunbek (square)",
    axis_names={"X": "H", "Y": "h", "Z": "Z"},
    orientations=_NSV,  # Table 9 (H N-S, h E-W, Z vertical)
    # Table 9 "(roughly) Coil constant": 57, 19, 37 µT/A
    approx_constants_nt_per_a={"X": 57_000.0, "Y": 19_000.0, "Z": 37_000.0},
    # Table 10 "Constant OVH (nT/A)": H 56929, h 19311, Z 37121
    true_constants_nt_per_a={"X": 56_929.0, "Y": 19_311.0, "Z": 37_121.0},
    # Table 11 (= Table 7): H-h 91.15°, Z-H 89.95°, h-Z 89.97° (Table 11 prints
    # the last pair as "Y-Z", Table 7 as "Z-h")
    true_axis_angles_deg={"XY": 91.15, "XZ": 89.95, "YZ": 89.97},
    # assumption: no limit in the thesis; the largest current it lists is
    # 1.0007 A (Table 5), and 1.2 A on any one axis stays within 20-120 µT
    max_current_a=1.2,
    # Table 9 "Earth's magnetic field": 20 300 / 0 / 44 100 nT
    # -> |B_E| = 48 548.2 nT, inclination 65.28°, declination 0 in the coil frame
    ambient_magnitude_nt=math.hypot(20_300.0, 44_100.0),
    ambient_inclination_deg=math.degrees(math.atan2(44_100.0, 20_300.0)),
    ambient_declination_deg=0.0,
    # 3.5 at Fig. 15: "the magnetic field noise was determined as ±5 nT"; 3.3:
    # "±5nT" for 20 s steps, used as 5/√3 nT (Table 5)
    ambient_half_range_nt=5.0,
    resistances_ohm={"X": 75.0, "Y": 28.0, "Z": 64.0},  # Table 9
    # Table 5 currents, applied with both polarities (3.5, Fig. 16)
    applied_currents_a={"X": (0.6135, -0.6135), "Y": (1.0007, -1.0007), "Z": (0.7051, -0.7051)},
    # assumptions: a noisier site (drift 0.05 nT/√s, an event of 20 nT about
    # every hour: traffic), World's default diurnal amplitude, 0.5 s lag
    # (a 50 µT step is ≈ 120 nT off 3 s after the switch, settled after ≈ 8 s)
    drift_nt_per_sqrt_s=0.05,
    diurnal_amplitude_nt=10.0,
    site_noise_correlation_s=20.0,
    disturbance_rate_per_h=1.0,
    disturbance_amplitude_nt=20.0,
    disturbance_duration_s=60.0,
    settling_time_constant_s=0.5,
    sources="thesis 3.3 (Table 5, Fig. 8), 3.5: Tables 7, 9, 10, 11, Fig. 15",
)

#: the presets by name
PRESETS: dict[str, CoilSystemPreset] = {p.name: p for p in (PTB, NIEMEGK, PRUHONICE)}


def get_preset(name: str) -> CoilSystemPreset:
    """The preset called ``name`` (case-insensitive): "ptb", "niemegk" or "pruhonice"."""
    try:
        return PRESETS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown preset {name!r} (use one of {sorted(PRESETS)})") from None


def world_for(preset_name: str, *, seed: int = 0, **overrides: Any) -> World:
    """A :class:`World` modelling preset ``preset_name``; ``overrides`` replace any of
    its :class:`World` keyword arguments (e.g. ``disturbance_rate_per_h=0``)."""
    return World(seed=seed, **(get_preset(preset_name).world_kwargs() | overrides))
