"""Physics model of the virtual lab: a tri-axial coil system in the Earth's field.

Coil frame: x along coil X (roughly N-S), z vertical. The magnetometer at the
centre sees

    B = B_E(t) + Σ_i S_i · I_i^eff(t) · e_i

with true coil constants S_i (nT/A) and slightly non-orthogonal unit axes e_i.
The ambient field is

    B_E(t) = B_0 + diurnal + random walk + site noise + disturbance events (+ injected offset)

- diurnal: a daily cosine, mostly horizontal (Sq current system), peak ≈ 11:00 UTC;
- random walk: slow drift, each component N(0, drift²·Δt) per step;
- site noise: coloured noise, an Ornstein–Uhlenbeck (continuous AR(1)) process
  per component with a stationary standard deviation and a correlation time;
  :mod:`gausslab.sim.presets` sizes it so a site's 5-minute peak-to-peak
  (SCIENCE §5) is the thesis's;
- disturbance events: Poisson events (rate per hour), each a smooth sin² bump
  of the ambient vector (a passing car), random direction, fixed peak and
  duration;
- injected offset: :attr:`World.disturbance_nt`, set by fault injection.

The coil field lags a commanded current change by a first-order response
(time constant ``settling_time_constant_s``: eddy currents in the coil former
and the building), so readings in a dead band after a switch are off; the
coil current itself, what an ammeter sees, follows at once. The Overhauser
reading is |B| plus white noise, quantised to 0.01 nT; outside 20–120 µT it
has no signal.

The true constants default to the PTB Braunbek results (thesis Table 14), so
they differ slightly from the approximate constants a lab would store; the
ambient default reproduces the Table 13 fields (|B_E| ≈ 49.1 µT). Every new
effect is off by default; the presets turn them on.

Deterministic for a seed: each random stream (ambient walk, site noise,
magnetometer noise and current ripple, each ammeter) is drawn by one emulator
thread only, so thread interleaving does not change any stream. Disturbance
events use no stream state at all: the events of each UTC hour are drawn from
a generator seeded by (seed, hour), so they are a pure function of the seed
and the time, whoever asks first and in whatever order.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime, timedelta
from typing import NamedTuple

import numpy as np

from gausslab.hardware.gsm19 import RANGE_NT

AXES = ("X", "Y", "Z")

#: true coil constants in nT/A (thesis Table 14, PTB Braunbek, OVH column)
TRUE_CONSTANTS_NT_PER_A: dict[str, float] = {"X": 46498.16, "Y": 48143.03, "Z": 49848.24}

#: ambient field in the coil frame in nT, fitted to the PTB fields of thesis Table 13
AMBIENT_NT = (18810.0, -15.0, 45390.0)

#: GSM-19 gradient tolerance
GRADIENT_TOLERANCE_NT_PER_M = 10_000.0

#: direction of the diurnal variation in the coil frame (unnormalised; mostly horizontal)
DIURNAL_DIRECTION = (0.8, 0.3, -0.5)

_ALWAYS = datetime.min.replace(tzinfo=UTC)
_KEPT_CHANGES = 256  # current changes kept per axis (readings are never that late)
_SETTLED_AFTER = 40.0  # time constants after which a lag is exactly settled (e⁻⁴⁰ ≈ 4e-18)
_EVENT_BLOCK = timedelta(hours=1)  # disturbance events are drawn per UTC hour
_EVENT_EPOCH = datetime(1, 1, 1, tzinfo=UTC)
_EVENT_CACHE_BLOCKS = 4096
# SeedSequence children: 0 walk, 1 magnetometer, 2-4 ammeters, 5 site noise,
# 6 disturbance events (grandchildren (6, hour)).
_SITE_STREAM, _EVENT_STREAM = 5, 6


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


def axis_directions_from_angles(
    xy_deg: float, xz_deg: float, yz_deg: float
) -> dict[str, np.ndarray]:
    """Unit coil axes with the given inter-axis angles in degrees (SCIENCE §3 frame).

    e_X = (1, 0, 0); e_Y = (cos α_XY, sin α_XY, 0);
    e_Z = (cos α_XZ, (cos α_YZ − cos α_XY·cos α_XZ)/sin α_XY, +√(1 − …)).
    """
    cxy, cxz, cyz = (math.cos(math.radians(a)) for a in (xy_deg, xz_deg, yz_deg))
    sxy = math.sin(math.radians(xy_deg))
    zy = (cyz - cxy * cxz) / sxy
    zz2 = 1.0 - cxz**2 - zy**2
    if sxy <= 0 or zz2 <= 0:
        raise ValueError(f"no three axes have the angles {xy_deg}, {xz_deg}, {yz_deg} deg")
    return {
        "X": np.array([1.0, 0.0, 0.0]),
        "Y": np.array([cxy, sxy, 0.0]),
        "Z": np.array([cxz, zy, math.sqrt(zz2)]),
    }


def ambient_vector_nt(
    magnitude_nt: float, inclination_deg: float, declination_deg: float = 0.0
) -> np.ndarray:
    """Ambient vector in the coil frame (z down) from magnitude, inclination and the
    declination measured from coil X towards coil Y."""
    inc, dec = math.radians(inclination_deg), math.radians(declination_deg)
    horizontal = magnitude_nt * math.cos(inc)
    return np.array(
        [horizontal * math.cos(dec), horizontal * math.sin(dec), magnitude_nt * math.sin(inc)]
    )


class Disturbance(NamedTuple):
    """One disturbance event: a sin² bump of the ambient vector."""

    start: datetime
    duration_s: float
    peak_nt: tuple[float, float, float]  #: ambient change at the middle of the event, nT

    def field_nt(self, t: datetime) -> np.ndarray:
        """The event's contribution to the ambient vector at ``t`` in nT."""
        x = (t - self.start).total_seconds() / self.duration_s
        if not 0.0 < x < 1.0:
            return np.zeros(3)
        return math.sin(math.pi * x) ** 2 * np.asarray(self.peak_nt)


def _as_utc(t: datetime) -> datetime:
    return t.replace(tzinfo=UTC) if t.tzinfo is None else t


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
    site_noise_nt : stationary standard deviation in nT of the coloured site
        noise on each ambient component (0: none, the default).
    site_noise_correlation_s : correlation time of the site noise in s
        (Ornstein–Uhlenbeck; 0 makes it white at the reading times).
    disturbance_rate_per_h : mean number of disturbance events per hour
        (Poisson; 0: none, the default).
    disturbance_amplitude_nt : peak magnitude in nT of each event's ambient-vector bump.
    disturbance_duration_s : duration of each event in s (sin² shape, peak at mid-time).
    settling_time_constant_s : time constant in s of the coil field's first-order
        lag behind a current change (0: instantaneous, the default).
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
        site_noise_nt: float = 0.0,
        site_noise_correlation_s: float = 20.0,
        disturbance_rate_per_h: float = 0.0,
        disturbance_amplitude_nt: float = 20.0,
        disturbance_duration_s: float = 60.0,
        settling_time_constant_s: float = 0.0,
    ) -> None:
        for name, value in [
            ("site_noise_nt", site_noise_nt),
            ("site_noise_correlation_s", site_noise_correlation_s),
            ("disturbance_rate_per_h", disturbance_rate_per_h),
            ("disturbance_amplitude_nt", disturbance_amplitude_nt),
            ("settling_time_constant_s", settling_time_constant_s),
        ]:
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        if not disturbance_duration_s > 0:
            raise ValueError(f"disturbance_duration_s must be > 0, got {disturbance_duration_s!r}")
        directions = axis_directions or default_axis_directions()
        self.seed = seed
        self.constants_nt_per_a = {a: float(constants_nt_per_a[a]) for a in AXES}
        self.directions = {a: _unit(directions[a]) for a in AXES}
        self.ambient_mean_nt = np.asarray(ambient_nt, dtype=float)
        self.noise_nt = noise_nt
        self.drift_nt_per_sqrt_s = drift_nt_per_sqrt_s
        self.diurnal_amplitude_nt = diurnal_amplitude_nt
        self.current_noise_a = current_noise_a
        self.gradient_nt_per_m = gradient_nt_per_m
        self.site_noise_nt = float(site_noise_nt)
        self.site_noise_correlation_s = float(site_noise_correlation_s)
        self.disturbance_rate_per_h = float(disturbance_rate_per_h)
        self.disturbance_amplitude_nt = float(disturbance_amplitude_nt)
        self.disturbance_duration_s = float(disturbance_duration_s)
        self.settling_time_constant_s = float(settling_time_constant_s)
        #: extra ambient offset in nT (a disturbance, set by fault injection)
        self.disturbance_nt = np.zeros(3)

        sequence = np.random.SeedSequence(seed)
        streams = [np.random.default_rng(s) for s in sequence.spawn(_SITE_STREAM + 1)]
        self._rng_ambient, self._rng_magnetometer = streams[0], streams[1]
        self._rng_ammeter = dict(zip(AXES, streams[2:5]))
        self._rng_site = streams[_SITE_STREAM]
        self._event_entropy = sequence.entropy
        self._event_blocks: dict[int, tuple[np.ndarray, np.ndarray]] = {}

        # Per axis, (since, current_a) changes in time order: a reading the
        # emulator computes late still sees the currents in effect at its time.
        self._changes: dict[str, list[tuple[datetime, float]]] = {a: [(_ALWAYS, 0.0)] for a in AXES}
        self._walk_nt = np.zeros(3)
        self._walk_time: datetime | None = None
        # Site noise starts in its stationary distribution.
        self._site_nt = self.site_noise_nt * self._rng_site.normal(size=3)
        # The diurnal variation is mostly horizontal (Sq current system).
        self._diurnal_direction = _unit(DIURNAL_DIRECTION)
        self._lock = threading.Lock()

    # -- currents -------------------------------------------------------------
    def set_current(self, axis: str, current_a: float, at: datetime | None = None) -> None:
        """Set the current in coil ``axis`` in A from time ``at`` on (None: for all time).

        0 A when the source's output is off. With settling, the coil field
        follows a change at ``at`` with the first-order lag; ``at=None`` is
        settled for all time.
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

    def _last_change_locked(self, axis: str, t: datetime) -> int:
        changes = self._changes[axis]
        for i in range(len(changes) - 1, -1, -1):
            if changes[i][0] <= t:
                return i
        return 0

    def _current_locked(self, axis: str, t: datetime | None) -> float:
        changes = self._changes[axis]
        if t is None:
            return changes[-1][1]
        return changes[self._last_change_locked(axis, t)][1]

    def currents_a(self, t: datetime | None = None) -> dict[str, float]:
        """The noise-free currents of all axes in A at ``t`` (default: the latest)."""
        with self._lock:
            return {a: self._current_locked(a, t) for a in AXES}

    def effective_current_a(self, axis: str, t: datetime) -> float:
        """The current in A that coil ``axis``'s field corresponds to at ``t``.

        The commanded current passed through the first-order settling lag; equal
        to :meth:`current_a` without settling or once a change has settled.
        """
        with self._lock:
            return self._effective_locked(axis, t)

    def effective_currents_a(self, t: datetime) -> dict[str, float]:
        """:meth:`effective_current_a` of all axes at ``t``."""
        with self._lock:
            return {a: self._effective_locked(a, t) for a in AXES}

    def _effective_locked(self, axis: str, t: datetime) -> float:
        tau = self.settling_time_constant_s
        changes = self._changes[axis]
        n = self._last_change_locked(axis, t)
        if tau <= 0.0 or n == 0:
            return changes[n][1]
        # Go back to the last change that followed a fully settled interval.
        j = n
        while j > 0 and (changes[j][0] - changes[j - 1][0]).total_seconds() < _SETTLED_AFTER * tau:
            j -= 1
        field_current = changes[j - 1][1] if j > 0 else changes[0][1]
        for k in range(j, n + 1):
            since, current = changes[k]
            until = changes[k + 1][0] if k < n else t
            decay = math.exp(-max(0.0, (until - since).total_seconds()) / tau)
            field_current = current + (field_current - current) * decay
        return field_current

    def settling_dead_band_s(self, step_nt: float, tolerance_nt: float = 0.01) -> float:
        """Time in s after a switch until the settling error is below ``tolerance_nt``.

        ``step_nt`` is the magnitude of the coil-field change in nT; the error
        of a total-field reading is at most the remaining vector error
        ``step_nt·exp(−t/τ)``. 0 without settling.
        """
        if self.settling_time_constant_s <= 0.0 or abs(step_nt) <= tolerance_nt:
            return 0.0
        return self.settling_time_constant_s * math.log(abs(step_nt) / tolerance_nt)

    def sample_current_a(self, axis: str) -> float:
        """The latest current in coil ``axis`` in A with current noise (what an ammeter sees)."""
        with self._lock:
            noise = self.current_noise_a * self._rng_ammeter[axis].normal()
            return self._current_locked(axis, None) + noise

    # -- disturbance events ---------------------------------------------------
    def _event_block_locked(self, block: int) -> tuple[np.ndarray, np.ndarray]:
        cached = self._event_blocks.get(block)
        if cached is not None:
            return cached
        sequence = np.random.SeedSequence(self._event_entropy, spawn_key=(_EVENT_STREAM, block))
        rng = np.random.default_rng(sequence)
        count = rng.poisson(self.disturbance_rate_per_h * _EVENT_BLOCK.total_seconds() / 3600)
        offsets_s = np.sort(rng.uniform(0.0, _EVENT_BLOCK.total_seconds(), count))
        directions = rng.normal(size=(count, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        if len(self._event_blocks) >= _EVENT_CACHE_BLOCKS:
            self._event_blocks.clear()
        self._event_blocks[block] = offsets_s, self.disturbance_amplitude_nt * directions
        return self._event_blocks[block]

    def _events_locked(self, start: datetime, end: datetime) -> list[Disturbance]:
        if self.disturbance_rate_per_h <= 0.0 or end <= start:
            return []
        start, end = _as_utc(start), _as_utc(end)
        events = []
        for block in range(
            (start - _EVENT_EPOCH) // _EVENT_BLOCK, (end - _EVENT_EPOCH) // _EVENT_BLOCK + 1
        ):
            origin = _EVENT_EPOCH + block * _EVENT_BLOCK
            for offset_s, peak in zip(*self._event_block_locked(block)):
                begin = origin + timedelta(seconds=float(offset_s))
                if start <= begin < end:
                    events.append(Disturbance(begin, self.disturbance_duration_s, tuple(peak)))
        return events

    def disturbances(self, start: datetime, end: datetime) -> list[Disturbance]:
        """The disturbance events that begin in [``start``, ``end``), in time order."""
        with self._lock:
            return self._events_locked(start, end)

    def _events_field_locked(self, t: datetime) -> np.ndarray:
        field = np.zeros(3)
        if self.disturbance_rate_per_h <= 0.0:
            return field
        since = t - timedelta(seconds=self.disturbance_duration_s)
        for event in self._events_locked(since, t + timedelta(microseconds=1)):
            field += event.field_nt(_as_utc(t))
        return field

    # -- fields ---------------------------------------------------------------
    def ambient_nt(self, t: datetime) -> np.ndarray:
        """Ambient field vector in nT at ``t``: mean + diurnal + walk and site noise so
        far + disturbance events at ``t`` + injected disturbance."""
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
            + self._site_nt
            + self._events_field_locked(t)
            + self.disturbance_nt
        )

    def coil_field_nt(self, currents_a: Mapping[str, float]) -> np.ndarray:
        """Field vector of the coils in nT for ``currents_a`` (A per axis, missing = 0),
        settled (no lag)."""
        field = np.zeros(3)
        for a in AXES:
            field += self.constants_nt_per_a[a] * currents_a.get(a, 0.0) * self.directions[a]
        return field

    def field_vector_nt(
        self, t: datetime, currents_a: Mapping[str, float] | None = None
    ) -> np.ndarray:
        """Noise-free field vector B_E(t) + coil field in nT in the coil frame at the centre;
        what a vector magnetometer there senses. Default: the coil field at ``t``,
        settling included; given ``currents_a``: their settled field."""
        currents = self.effective_currents_a(t) if currents_a is None else currents_a
        return self.ambient_nt(t) + self.coil_field_nt(currents)

    def total_field_nt(self, t: datetime, currents_a: Mapping[str, float] | None = None) -> float:
        """Noise-free total field |B_E(t) + coil field| in nT (default: the coil field at
        ``t``, settling included)."""
        return float(np.linalg.norm(self.field_vector_nt(t, currents_a)))

    def axis_angle_deg(self, a: str, b: str) -> float:
        """True angle between coil axes ``a`` and ``b`` in degrees."""
        cosine = float(np.dot(self.directions[a], self.directions[b]))
        return math.degrees(math.acos(max(-1.0, min(1.0, cosine))))

    def measure_total_field(self, t: datetime) -> tuple[float, int]:
        """One Overhauser measurement at ``t``: (field in nT quantised to 0.01, quality).

        Advances the ambient random walk and site noise to ``t`` (call with
        increasing ``t``). Out of the 20-120 µT range the sensor has no signal:
        ``(0.0, 0)``.
        """
        with self._lock:
            if self._walk_time is not None and t > self._walk_time:
                dt = (t - self._walk_time).total_seconds()
                self._walk_nt += (
                    self.drift_nt_per_sqrt_s * math.sqrt(dt) * self._rng_ambient.normal(size=3)
                )
                if self.site_noise_nt > 0.0:
                    tau = self.site_noise_correlation_s
                    keep = math.exp(-dt / tau) if tau > 0.0 else 0.0
                    fresh = self.site_noise_nt * math.sqrt(1.0 - keep * keep)
                    self._site_nt = keep * self._site_nt + fresh * self._rng_site.normal(size=3)
            self._walk_time = t if self._walk_time is None else max(t, self._walk_time)
            ripple = self.current_noise_a * self._rng_magnetometer.normal(size=3)
            currents = {a: self._effective_locked(a, t) + r for a, r in zip(AXES, ripple)}
            total = float(np.linalg.norm(self._ambient_locked(t) + self.coil_field_nt(currents)))
            noise, quality = self.noise_nt, 99
            if self.gradient_nt_per_m > GRADIENT_TOLERANCE_NT_PER_M:
                noise, quality = 10 * self.noise_nt, 40
            total += noise * self._rng_magnetometer.normal()
        if not RANGE_NT[0] <= total <= RANGE_NT[1]:
            return 0.0, 0
        return round(total, 2), quality
