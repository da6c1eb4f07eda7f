"""Driver for the GEM Systems GSM-19 Overhauser magnetometer, continuous or triggered.

Protocol (assumed; in continuous mode the instrument only talks)
---------------------------------------------------------------
In continuous (base-station) mode the GSM-19 sends one ASCII line per cycle
(3 s by default) on RS-232, 9600 8N1::

    HHMMSS.s FFFFF.ff QQ<CR><LF>
    b"194512.3 48532.17 99\\r\\n"

- ``HHMMSS.s``: UTC time of day of the reading, tenths of a second. The line
  carries **no date**: the driver takes the date from the station clock and
  picks the day that puts the reading nearest to the clock's time, which
  handles midnight rollover in both directions (a ``235959.9`` read just after
  midnight belongs to the previous day).
- ``FFFFF.ff``: total field in nT, two decimals (six integer digits above
  99 999.99 nT; ``00000.00`` when the sensor has no signal).
- ``QQ``: two-digit quality number, 99 best; low values flag out-of-range
  field or excessive gradient.
- Fields are separated by one or more spaces. Anything else is malformed and
  raises :class:`MalformedResponse` showing the exact bytes.

A reading whose time is not later than the previous one's raises
:class:`InstrumentError`: the instrument takes one reading per cycle, so a
repeated time stamp means its output is frozen.

In **triggered** mode the instrument stays silent until asked:

================  ===============================  =====================
driver writes     instrument answers               meaning
================  ===============================  =====================
``b"T\\r\\n"``    ``b"194512.3 48532.17 99\\r\\n"``  one reading taken now
================  ===============================  =====================

The answer has the continuous-mode format. A reading older than the trigger
by more than one cycle raises :class:`InstrumentError` (a frozen output
repeating an old line, or an instrument clock not set to UTC).

The instrument's own clock must be set to UTC (station procedure).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from datetime import UTC, datetime, time, timedelta
from typing import Literal

from gausslab.hardware.clock import Clock
from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.transport import Transport

log = logging.getLogger(__name__)

TERMINATOR = b"\r\n"
#: triggered mode: ask for one reading
TRIGGER = b"T\r\n"
MODES = ("continuous", "triggered")
#: total field the GSM-19 Overhauser sensor can measure, nT (20-120 µT)
RANGE_NT = (20_000.0, 120_000.0)
_LINE = re.compile(rb"(\d{2})(\d{2})(\d{2})\.(\d) +(\d{5,6}\.\d{2}) +(\d{2})\r\n")


@dataclass(frozen=True)
class Reading:
    """One magnetometer reading."""

    time: datetime  #: UTC instant of the reading
    field_nt: float  #: total field in nT
    quality: int  #: 0-99, 99 best


def parse_line(line: bytes, reference: datetime) -> Reading:
    """Parse one GSM-19 line (with its CR LF) into a :class:`Reading`.

    Parameters
    ----------
    line : the exact bytes received, e.g. ``b"194512.3 48532.17 99\\r\\n"``.
    reference : a UTC instant within 12 h of the reading (the station clock's
        "now", or the previous reading's time when parsing a log); supplies
        the date.
    """
    match = _LINE.fullmatch(line)
    if match is None:
        raise MalformedResponse(f"GSM-19: malformed line {line!r}", line)
    hh, mm, ss, tenth = (int(g) for g in match.group(1, 2, 3, 4))
    if hh > 23 or mm > 59 or ss > 59:
        raise MalformedResponse(f"GSM-19: impossible time of day in {line!r}", line)
    reference = reference.astimezone(UTC)
    same_day = datetime.combine(reference.date(), time(hh, mm, ss, tenth * 100_000), tzinfo=UTC)
    # The day (previous, same, next) that puts the reading nearest the reference.
    stamp = min(
        (same_day + timedelta(days=d) for d in (-1, 0, 1)),
        key=lambda candidate: abs(candidate - reference),
    )
    return Reading(time=stamp, field_nt=float(match.group(5)), quality=int(match.group(6)))


#: wall seconds added to every reading timeout: under an accelerated clock three cycles are
#: a few tens of ms, shorter than a busy computer may leave a process unscheduled
SCHEDULING_MARGIN_S = 2.0


class GSM19:
    """GSM-19 Overhauser magnetometer, streaming (continuous mode) or triggered.

    Parameters
    ----------
    transport : the serial link (continuous mode only reads from it).
    clock : the station clock; supplies the date of each reading.
    cycle_s : the instrument's cycle in station seconds (sets the default timeout).
    mode : ``"continuous"`` (the instrument streams) or ``"triggered"`` (the
        driver writes :data:`TRIGGER` for each reading).
    """

    def __init__(
        self,
        transport: Transport,
        clock: Clock,
        *,
        cycle_s: float = 3.0,
        mode: Literal["continuous", "triggered"] = "continuous",
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"GSM-19 mode must be one of {MODES}, got {mode!r}")
        self.transport = transport
        self.clock = clock
        self.cycle_s = cycle_s
        self.mode = mode
        # After a flush the first bytes may be the tail of a line in flight.
        self._maybe_partial = True
        self._previous: Reading | None = None

    @property
    def default_timeout(self) -> float:
        """Wall seconds to wait for a reading: three cycles plus scheduling margin."""
        return 3 * self.cycle_s / self.clock.acceleration + SCHEDULING_MARGIN_S

    def read_reading(self, timeout: float | None = None) -> Reading:
        """Return the next reading; wait at most ``timeout`` wall seconds.

        Continuous mode: the next streamed line. Triggered mode: :meth:`trigger`.
        Raises :class:`InstrumentTimeout` when no complete line arrives,
        :class:`MalformedResponse` for a line that does not parse and
        :class:`InstrumentError` for a frozen output.
        """
        if self.mode == "triggered":
            return self.trigger(timeout)
        timeout = self.default_timeout if timeout is None else timeout
        while True:
            line = self._read_line(timeout)
            try:
                reading = parse_line(line, self.clock.now())
            except MalformedResponse:
                if self._maybe_partial:
                    self._maybe_partial = False
                    log.debug("GSM-19: dropped partial line %r after flush", line)
                    continue
                raise
            self._maybe_partial = False
            previous, self._previous = self._previous, reading
            if previous is not None and reading.time <= previous.time:
                raise InstrumentError(
                    f"GSM-19 output frozen: {line!r} is not later than the previous reading"
                    f" ({previous.time:%H:%M:%S.%f})"
                )
            return reading

    def trigger(self, timeout: float | None = None) -> Reading:
        """Take one reading now (triggered mode): write ``b"T\\r\\n"``, read the answer.

        Waits at most ``timeout`` wall seconds (default: one cycle plus
        scheduling margin).
        """
        if timeout is None:
            timeout = self.cycle_s / self.clock.acceleration + SCHEDULING_MARGIN_S
        # Drop a late answer to an earlier, timed-out trigger.
        self.transport.clear_input()
        triggered = self.clock.now()
        self.transport.write(TRIGGER)
        line = self._read_line(timeout)
        reading = parse_line(line, self.clock.now())
        self._previous = reading
        age_s = (triggered - reading.time).total_seconds()
        if age_s > self.cycle_s:
            raise InstrumentError(
                f"GSM-19 answered the trigger with {line!r}, {age_s:.1f} s older than the"
                " trigger (frozen output, or instrument clock not set to UTC)"
            )
        return reading

    def _read_line(self, timeout: float) -> bytes:
        try:
            return self.transport.read_line(timeout, TERMINATOR)
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                f"GSM-19 sent no reading within {timeout:g} s (received {exc.received!r})",
                exc.received,
            ) from exc

    @property
    def field_nt(self) -> float:
        """Measure the total field in nT (the next reading)."""
        return self.read_reading().field_nt

    def flush(self) -> None:
        """Discard readings received but not yet read (e.g. before a current switch)."""
        self.transport.clear_input()
        self._maybe_partial = True

    def close(self) -> None:
        """Release the serial port."""
        self.transport.close()
