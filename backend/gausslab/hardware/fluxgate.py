"""Driver for a digital tri-axial fluxgate magnetometer streaming ASCII samples.

Protocol (assumed; the instrument only talks, the driver never writes)
---------------------------------------------------------------------
The sensor electronics send one line per sample at a fixed rate (10 samples/s
by default) on RS-232, 9600 8N1 (or a TCP serial server, ``socket://``)::

    ±DDDDDD.DD[*] ±DDDDDD.DD[*] ±DDDDDD.DD[*]<CR><LF>
    b"+018812.34 -000015.20 +045390.55\\r\\n"

========  ===============================================================
field     meaning
========  ===============================================================
1, 2, 3   outputs of the sensor axes U, V, W in nT: sign, six integer
          digits, two decimals (0.01 nT resolution), one space between
``*``     directly after a value: that axis is **overloaded** (beyond the
          ±100 000 nT range); the value is then the clipped range limit,
          e.g. ``b"+100000.00* -000015.20 +045390.55\\r\\n"``
========  ===============================================================

Anything else raises :class:`MalformedResponse` with the exact bytes.

The line carries no time: the driver stamps each sample with the **station
clock** when the line is read. Read continuously, or :meth:`Fluxgate.flush`
first, so that no old line from the port's buffer gets a fresh time.

The outputs are the raw axis readings of the device under calibration, not
the field: axis k reads ``O_k + S_k·(n_k·B)`` with its offset O, scale S and
(non-orthogonal, slightly rotated) axis direction n_k, which is what
:mod:`gausslab.science.magnetometer` fits.

A sensor whose electronics hang may repeat its last line forever; the driver
raises :class:`InstrumentError` after ``frozen_after`` identical lines in a
row (noise makes two genuine successive lines differ in at least one digit).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime

from gausslab.hardware.clock import Clock
from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.transport import Transport

log = logging.getLogger(__name__)

TERMINATOR = b"\r\n"
#: measuring range of each axis, ±nT
RANGE_NT = 100_000.0
#: samples per second of the default configuration
RATE_HZ = 10.0
_VALUE = rb"([+-]\d{6}\.\d{2})(\*?)"
_LINE = re.compile(_VALUE + b" " + _VALUE + b" " + _VALUE + rb"\r\n")

Vector = tuple[float, float, float]


@dataclass(frozen=True)
class FluxgateReading:
    """One sample: unpacks as ``time, (bu, bv, bw) = reading``."""

    time: datetime  #: UTC instant (station clock) the line was read
    field_nt: Vector  #: outputs of the axes U, V, W in nT
    overload: tuple[bool, bool, bool] = (False, False, False)  #: per axis, beyond range

    @property
    def overloaded(self) -> bool:
        """Whether any axis is beyond its range (the sample is not a measurement)."""
        return any(self.overload)

    def __iter__(self) -> Iterator[object]:
        return iter((self.time, self.field_nt))


def parse_line(line: bytes) -> tuple[Vector, tuple[bool, bool, bool]]:
    """Parse one line (with its CR LF) into ``((bu, bv, bw) in nT, overload flags)``.

    Parameters
    ----------
    line : the exact bytes received, e.g. ``b"+018812.34 -000015.20 +045390.55\\r\\n"``.
    """
    match = _LINE.fullmatch(line)
    if match is None:
        raise MalformedResponse(f"fluxgate: malformed line {line!r}", line)
    values = match.group(1, 3, 5)
    flags = match.group(2, 4, 6)
    field = (float(values[0]), float(values[1]), float(values[2]))
    overload = (flags[0] == b"*", flags[1] == b"*", flags[2] == b"*")
    return field, overload


#: wall seconds added to every reading timeout (scheduling of a busy computer)
SCHEDULING_MARGIN_S = 1.0


class Fluxgate:
    """Tri-axial fluxgate magnetometer streaming samples.

    Parameters
    ----------
    transport : the serial link (the driver only reads from it).
    clock : the station clock; stamps each sample.
    rate_hz : the instrument's sample rate in samples per station second (sets
        the default timeout).
    frozen_after : identical successive lines that mean a hung instrument
        (None: never conclude that). Overloaded lines are exempt, since a
        saturated axis legitimately repeats its limit.
    """

    def __init__(
        self,
        transport: Transport,
        clock: Clock,
        *,
        rate_hz: float = RATE_HZ,
        frozen_after: int | None = 10,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        if frozen_after is not None and frozen_after < 2:
            raise ValueError(f"frozen_after must be >= 2 or None, got {frozen_after!r}")
        self.transport = transport
        self.clock = clock
        self.rate_hz = float(rate_hz)
        self.frozen_after = frozen_after
        # After a flush the first bytes may be the tail of a line in flight.
        self._maybe_partial = True
        self._last_line = b""
        self._repeats = 0

    @property
    def default_timeout(self) -> float:
        """Wall seconds to wait for a sample: three sample periods plus scheduling margin."""
        return 3 / self.rate_hz / self.clock.acceleration + SCHEDULING_MARGIN_S

    def read_reading(self, timeout: float | None = None) -> FluxgateReading:
        """Return the next streamed sample; wait at most ``timeout`` wall seconds.

        Raises :class:`InstrumentTimeout` when no complete line arrives,
        :class:`MalformedResponse` for a line that does not parse and
        :class:`InstrumentError` when the output is frozen.
        """
        timeout = self.default_timeout if timeout is None else timeout
        while True:
            try:
                line = self.transport.read_line(timeout, TERMINATOR)
            except InstrumentTimeout as exc:
                raise InstrumentTimeout(
                    f"fluxgate sent no sample within {timeout:g} s (received {exc.received!r})",
                    exc.received,
                ) from exc
            stamp = self.clock.now()
            try:
                field, overload = parse_line(line)
            except MalformedResponse:
                if self._maybe_partial:
                    self._maybe_partial = False
                    log.debug("fluxgate: dropped partial line %r after flush", line)
                    continue
                raise
            self._maybe_partial = False
            self._check_frozen(line, overloaded=any(overload))
            return FluxgateReading(time=stamp, field_nt=field, overload=overload)

    def _check_frozen(self, line: bytes, *, overloaded: bool) -> None:
        if line == self._last_line and not overloaded:
            self._repeats += 1
        else:
            self._last_line, self._repeats = line, 1
        if self.frozen_after is not None and self._repeats >= self.frozen_after:
            raise InstrumentError(
                f"fluxgate output frozen: {line!r} received {self._repeats} times in a row"
            )

    def readings(
        self, count: int | None = None, *, timeout: float | None = None
    ) -> Iterator[FluxgateReading]:
        """Yield the next ``count`` samples (None: for ever), each within ``timeout``."""
        taken = 0
        while count is None or taken < count:
            yield self.read_reading(timeout)
            taken += 1

    @property
    def field_nt(self) -> Vector:
        """Measure the axis outputs (bu, bv, bw) in nT (the next streamed sample)."""
        return self.read_reading().field_nt

    def flush(self) -> None:
        """Discard samples received but not yet read (e.g. before a current switch)."""
        self.transport.clear_input()
        self._maybe_partial = True

    def close(self) -> None:
        """Release the serial port."""
        self.transport.close()
