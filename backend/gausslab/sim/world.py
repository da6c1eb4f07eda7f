"""Physics model of the virtual lab: a tri-axial coil system in the Earth's field.

Coil frame: x along coil X (roughly N-S), z vertical. The magnetometer at the
centre sees

    B = B_E(t) + Σ_i S_i · I_i · e_i

with true coil constants S_i (nT/A), slightly non-orthogonal unit axes e_i,
and an ambient field B_E(t) = B_0 + diurnal + random walk (+ disturbance).
The Overhauser reading is |B| plus white noise, quantised to 0.01 nT.

The true constants default to the PTB Braunbek results (thesis Table 14), so
they differ slightly from the approximate constants a lab would store; the
ambient default reproduces the Table 13 fields (|B_E| ≈ 49.1 µT).

Deterministic for a seed: each random stream (ambient walk, magnetometer
noise and current ripple, each ammeter) is drawn by one emulator thread only,
so thread interleaving does not change any stream.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime

import numpy as np

from gausslab.hardware.gsm19 import RANGE_NT

AXES = ("X", "Y", "Z")

#: true coil constants in nT/A (thesis Table 14, PTB Braunbek, OVH column)
TRUE_CONSTANTS_NT_PER_A: dict[str, float] = {"X": 46498.16, "Y": 48143.03, "Z": 49848.24}

#: ambient field in the coil frame in nT, fitted to the PTB fields of thesis Table 13
AMBIENT_NT = (18810.0, -15.0, 45390.0)

#: GSM-19 gradient tolerance
GRADIENT_TOLERANCE_NT_PER_M = 10_000.0

_ALWAYS = datetime.min.replace(tzinfo=UTC)
_KEPT_CHANGES = 256  # current changes kept per axis (readings are never that late)


def _unit(v: Sequence[float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


def default_axis_directions() -> dict[str, np.ndarray]:
    """Slightly non-orthogonal axes: X∠Y = 89.988°, X∠Z ≈ 89.992°, Y∠Z ≈ 90.005°."""
    d = math.radians
    return {
        "X": np.array([1.0, 0.0, 0.0]),
        "Y": _unit([math.sin(d(0.012)), math.cos(d(0.012)), 0.0]),
        "Z": _unit([math.tan(d(0.008)), math.tan(d(-0.005)), 1.0]),
    }


class World:
    """The coil system, its currents and the ambient field. Thread-safe.

    Parameters
    ----------
    seed : seeds every random stream.
    constants_nt_per_a : true coil constants per axis in nT/A.
    axis_directions : axis directions (normalised here) in the coil frame.
    ambient_nt : mean ambient field vector in nT.
    noise_nt : magnetometer white noise (standard deviation) in nT.
    drift_nt_per_sqrt_s : random-walk step of each ambient component in nT/√s.
    diurnal_amplitude_nt : amplitude of the daily variation in nT (peak ≈ 11:00 UTC).
    current_noise_a : current noise of every source (standard deviation) in A.
    gradient_nt_per_m : field gradient at the sensor; above the GSM-19
        tolerance the quality drops and the noise grows.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        constants_nt_per_a: Mapping[str, float] = TRUE_CONSTANTS_NT_PER_A,
        axis_directions: Mapping[str, Sequence[float]] | None = None,
        ambient_nt: Sequence[float] = AMBIENT_NT,
        noise_nt: float = 0.05,
        drift_nt_per_sqrt_s: float = 0.02,
        diurnal_amplitude_nt: float = 10.0,
        current_noise_a: float = 1e-6,
        gradient_nt_per_m: float = 0.0,
    ) -> None:
        directions = axis_directions or default_axis_directions()
        self.constants_nt_per_a = {a: float(constants_nt_per_a[a]) for a in AXES}
        self.directions = {a: _unit(directions[a]) for a in AXES}
        self.ambient_mean_nt = np.asarray(ambient_nt, dtype=float)
        self.noise_nt = noise_nt
        self.drift_nt_per_sqrt_s = drift_nt_per_sqrt_s
        self.diurnal_amplitude_nt = diurnal_amplitude_nt
        self.current_noise_a = current_noise_a
        self.gradient_nt_per_m = gradient_nt_per_m
        #: extra ambient offset in nT (a disturbance, set by fault injection)
        self.disturbance_nt = np.zeros(3)

        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)]
        self._rng_ambient, self._rng_magnetometer = streams[0], streams[1]
        self._rng_ammeter = dict(zip(AXES, streams[2:]))

        # Per axis, (since, current_a) changes in time order: a reading the
        # emulator computes late still sees the currents in effect at its time.
        self._changes: dict[str, list[tuple[datetime, float]]] = {a: [(_ALWAYS, 0.0)] for a in AXES}
        self._walk_nt = np.zeros(3)
        self._walk_time: datetime | None = None
        # The diurnal variation is mostly horizontal (Sq current system).
        self._diurnal_direction = _unit([0.8, 0.3, -0.5])
        self._lock = threading.Lock()

    # -- currents -------------------------------------------------------------
    def set_current(self, axis: str, current_a: float, at: datetime | None = None) -> None:
        """Set the current in coil ``axis`` in A from time ``at`` on (None: for all time).

        0 A when the source's output is off.
        """
        with self._lock:
            changes = self._changes[axis]
            if at is None:
                changes[:] = [(_ALWAYS, float(current_a))]
            else:
                changes.append((at, float(current_a)))
                del changes[:-_KEPT_CHANGES]

    def current_a(self, axis: str, t: datetime | None = None) -> float:
        """The noise-free current in coil ``axis`` in A at ``t`` (default: the latest)."""
        with self._lock:
            return self._current_locked(axis, t)

    def _current_locked(self, axis: str, t: datetime | None) -> float:
        changes = self._changes[axis]
        if t is None:
            return changes[-1][1]
        for since, current_a in reversed(changes):
            if since <= t:
                return current_a
        return changes[0][1]

    def currents_a(self, t: datetime | None = None) -> dict[str, float]:
        """The noise-free currents of all axes in A at ``t`` (default: the latest)."""
        with self._lock:
            return {a: self._current_locked(a, t) for a in AXES}

    def sample_current_a(self, axis: str) -> float:
        """The latest current in coil ``axis`` in A with current noise (what an ammeter sees)."""
        with self._lock:
            noise = self.current_noise_a * self._rng_ammeter[axis].normal()
            return self._current_locked(axis, None) + noise

    # -- fields ---------------------------------------------------------------
    def ambient_nt(self, t: datetime) -> np.ndarray:
        """Ambient field vector in nT at ``t`` (mean + diurnal + walk so far + disturbance)."""
        with self._lock:
            return self._ambient_locked(t)

    def _ambient_locked(self, t: datetime) -> np.ndarray:
        seconds_of_day = t.hour * 3600 + t.minute * 60 + t.second + t.microsecond * 1e-6
        diurnal = self.diurnal_amplitude_nt * math.cos(
            2 * math.pi * (seconds_of_day - 11 * 3600) / 86400
        )
        return (
            self.ambient_mean_nt
            + diurnal * self._diurnal_direction
            + self._walk_nt
            + self.disturbance_nt
        )

    def coil_field_nt(self, currents_a: Mapping[str, float]) -> np.ndarray:
        """Field vector of the coils in nT for ``currents_a`` (A per axis, missing = 0)."""
        field = np.zeros(3)
        for a in AXES:
            field += self.constants_nt_per_a[a] * currents_a.get(a, 0.0) * self.directions[a]
        return field

    def field_vector_nt(
        self, t: datetime, currents_a: Mapping[str, float] | None = None
    ) -> np.ndarray:
        """Noise-free field vector B_E(t) + coil field in nT in the coil frame at the centre
        (default: the currents at ``t``); what a vector magnetometer there senses."""
        currents = self.currents_a(t) if currents_a is None else currents_a
        return self.ambient_nt(t) + self.coil_field_nt(currents)

    def total_field_nt(self, t: datetime, currents_a: Mapping[str, float] | None = None) -> float:
        """Noise-free total field |B_E(t) + coil field| in nT (default: the currents at ``t``)."""
        return float(np.linalg.norm(self.field_vector_nt(t, currents_a)))

    def axis_angle_deg(self, a: str, b: str) -> float:
        """True angle between coil axes ``a`` and ``b`` in degrees."""
        cosine = float(np.dot(self.directions[a], self.directions[b]))
        return math.degrees(math.acos(max(-1.0, min(1.0, cosine))))

    def measure_total_field(self, t: datetime) -> tuple[float, int]:
        """One Overhauser measurement at ``t``: (field in nT quantised to 0.01, quality).

        Advances the ambient random walk to ``t`` (call with increasing ``t``).
        Out of the 20-120 µT range the sensor has no signal: ``(0.0, 0)``.
        """
        with self._lock:
            if self._walk_time is not None and t > self._walk_time:
                dt = (t - self._walk_time).total_seconds()
                self._walk_nt += (
                    self.drift_nt_per_sqrt_s * math.sqrt(dt) * self._rng_ambient.normal(size=3)
                )
            self._walk_time = t if self._walk_time is None else max(t, self._walk_time)
            ripple = self.current_noise_a * self._rng_magnetometer.normal(size=3)
            currents = {a: self._current_locked(a, t) + r for a, r in zip(AXES, ripple)}
            total = float(np.linalg.norm(self._ambient_locked(t) + self.coil_field_nt(currents)))
            noise, quality = self.noise_nt, 99
            if self.gradient_nt_per_m > GRADIENT_TOLERANCE_NT_PER_M:
                noise, quality = 10 * self.noise_nt, 40
            total += noise * self._rng_magnetometer.normal()
        if not RANGE_NT[0] <= total <= RANGE_NT[1]:
            return 0.0, 0
        return round(total, 2), quality
