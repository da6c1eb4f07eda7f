"""An emulated digital tri-axial fluxgate: the device under calibration, on a pty.

It senses the noise-free field vector of the world at the centre of the coil
system (``world.field_vector_nt(t)``, coil frame) and streams the line format
of :mod:`gausslab.hardware.fluxgate` at ``rate_hz`` samples per simulated
second. Its imperfections are those :mod:`gausslab.science.magnetometer`
calibrates, so a calibration run can be checked against the truth:

    E = O + S ⊙ (P·Rᵀ·B) + noise

- ``offset_nt`` O and ``sensitivity`` S per axis U, V, W;
- ``delta_deg`` (u1, u2, u3): Olsen non-orthogonality angles; the sensor axes
  are the rows of P = :func:`~gausslab.science.magnetometer.non_orthogonality_matrix`
  in the sensor's orthonormal frame (U along x̂, V in the x̂ŷ-plane);
- ``mounting_deg``: the sensor frame is the coil frame rotated by this
  rotation vector (degrees, about coil x, y, z; R active), so a coil-frame
  field has sensor-frame coordinates Rᵀ·B and the axes in the coil frame are
  the rows of P·Rᵀ (:attr:`FluxgateEmulator.axes`), the ``axes`` that
  :func:`~gausslab.science.magnetometer.calibrate_in_coil_system` fits;
- ``noise_nt``: white noise per axis; outputs quantised to 0.01 nT;
- ``range_nt``: an axis beyond ±range reads the limit and is flagged ``*``.

Faults (``emulator.fault = ...``): ``"silent"`` (stops sending), ``"garbage"``
(unparseable lines), ``"frozen"`` (repeats its last line for ever at the
sample rate), ``"disconnect"`` (the port vanishes like an unplugged USB
adapter; clearing the fault plugs it in again on a new ``port``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from datetime import datetime, timedelta

import numpy as np
from scipy.spatial.transform import Rotation

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.fluxgate import RANGE_NT, RATE_HZ
from gausslab.science.magnetometer import non_orthogonality_matrix
from gausslab.sim.emulators import _Emulator
from gausslab.sim.world import World

#: the default device under test (a plausible, uncalibrated fluxgate)
SENSITIVITY = (1.00120, 0.99870, 1.00045)
OFFSET_NT = (12.4, -7.9, 3.1)
DELTA_DEG = (0.020, -0.035, 0.015)
MOUNTING_DEG = (0.15, -0.10, 0.25)


def format_line(output_nt: Sequence[float], overload: Sequence[bool]) -> bytes:
    """The exact line for axis outputs in nT, e.g. ``b"+018812.34 -000015.20 +045390.55\\r\\n"``."""
    fields = (
        f"{value:+010.2f}" + ("*" if over else "") for value, over in zip(output_nt, overload)
    )
    return (" ".join(fields) + "\r\n").encode("ascii")


class FluxgateEmulator(_Emulator):
    """Digital fluxgate streaming one line per sample on a pty.

    Parameters
    ----------
    world : the physics model it senses (``world.field_vector_nt``).
    clock : simulated time of each sample.
    rate_hz : samples per simulated second.
    sensitivity : scale factors S of the axes U, V, W (dimensionless).
    offset_nt : offsets O of the axes in nT.
    delta_deg : Olsen non-orthogonality angles (u1, u2, u3) in degrees.
    mounting_deg : rotation vector of the sensor frame relative to the coil frame, degrees.
    noise_nt : white noise per axis (standard deviation) in nT.
    range_nt : measuring range ±nT of each axis.
    seed : seeds the noise (the emulator's own stream).
    """

    faults = ("silent", "garbage", "frozen", "disconnect")

    def __init__(
        self,
        world: World,
        clock: AcceleratedClock,
        *,
        rate_hz: float = RATE_HZ,
        sensitivity: Sequence[float] = SENSITIVITY,
        offset_nt: Sequence[float] = OFFSET_NT,
        delta_deg: Sequence[float] = DELTA_DEG,
        mounting_deg: Sequence[float] = MOUNTING_DEG,
        noise_nt: float = 0.05,
        range_nt: float = RANGE_NT,
        seed: int = 0,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        super().__init__("fluxgate")
        self.world = world
        self.clock = clock
        self.period = timedelta(seconds=1 / rate_hz)
        self.sensitivity = np.asarray(sensitivity, dtype=float)
        self.offset_nt = np.asarray(offset_nt, dtype=float)
        self.delta_deg = np.asarray(delta_deg, dtype=float)
        self.mounting_deg = np.asarray(mounting_deg, dtype=float)
        for name, value in (
            ("sensitivity", self.sensitivity),
            ("offset_nt", self.offset_nt),
            ("delta_deg", self.delta_deg),
            ("mounting_deg", self.mounting_deg),
        ):
            if value.shape != (3,):
                raise ValueError(f"{name} must have 3 components, got {value.shape}")
        self.noise_nt = noise_nt
        self.range_nt = range_nt
        #: rotation matrix R of the mounting (sensor frame = R · coil frame)
        self.mounting = Rotation.from_rotvec(np.radians(self.mounting_deg)).as_matrix()
        #: sensor axes U, V, W as unit row vectors in the coil frame (P·Rᵀ)
        self.axes = non_orthogonality_matrix(delta_deg=self.delta_deg) @ self.mounting.T
        self._rng = np.random.default_rng(seed)
        self.sent = 0  #: lines written
        self.dropped = 0  #: lines dropped because nobody was reading
        #: (simulated time, line) of the last lines written
        self.history: deque[tuple[datetime, bytes]] = deque(maxlen=2000)
        self._last_line: bytes | None = None

    def expected_output_nt(self, field_nt: Sequence[float]) -> np.ndarray:
        """Noise-free, unclipped axis outputs O + S ⊙ (axes·B) for a coil-frame field in nT."""
        return self.offset_nt + self.sensitivity * (self.axes @ np.asarray(field_nt, dtype=float))

    def sample(self, t: datetime) -> tuple[np.ndarray, np.ndarray]:
        """One sample at ``t``: (outputs in nT clipped to the range, overload flags)."""
        output = self.expected_output_nt(self.world.field_vector_nt(t))
        output = output + self.noise_nt * self._rng.normal(size=3)
        overload = np.abs(output) > self.range_nt
        return np.clip(output, -self.range_nt, self.range_nt), overload

    def line(self, t: datetime) -> bytes:
        """Take the sample at ``t`` and format it (exact bytes, CR LF)."""
        output, overload = self.sample(t)
        if self.fault == "garbage":
            return b"+01#812.34 -0000\x0015.20 +04539?.55\r\n"
        return format_line(output, overload)

    def _run(self) -> None:
        tick = self.clock.now()
        while not self._stop.is_set():
            if not self._plugged():
                self._stop.wait(0.02)
                continue
            wall_lag_s = (self.clock.now() - tick).total_seconds() / self.clock.acceleration
            if wall_lag_s < 0:
                self._stop.wait(-wall_lag_s)
                continue
            # Catch up after scheduling delays; skip samples only after a real
            # suspension (a second or more of wall time).
            if wall_lag_s > 1.0:
                tick += int((self.clock.now() - tick) / self.period) * self.period
            if self.fault == "frozen" and self._last_line is not None:
                line = self._last_line
            else:
                line = self._last_line = self.line(tick)
            if self.fault != "silent":
                # In the history before the driver can read it; taken back if dropped.
                self.history.append((tick, line))
                if self.pty.send(line):
                    self.sent += 1
                else:
                    self.history.pop()
                    self.dropped += 1
            tick += self.period
