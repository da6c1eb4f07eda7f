"""Driver for the HP/Agilent/Keysight 3458A multimeter measuring DC voltage (HP-ML, not SCPI).

The 3458A has GPIB only; the driver takes any GPIB transport, normally a
:class:`~gausslab.hardware.prologix.PrologixGpib` (whose serial bytes are in
:mod:`gausslab.hardware.prologix`). Commands end in LF, sent with EOI; every
answer ends in CR LF, with EOI on the LF once ``END ALWAYS`` is set.

Protocol (bytes to and from the instrument)
-------------------------------------------
=======================  =============================  ============================================
driver writes            instrument answers             meaning
=======================  =============================  ============================================
``b"PRESET NORM\\n"``    (nothing)                      known starting state
``b"END ALWAYS\\n"``     (nothing)                      EOI with the last byte of every answer, so a
                                                        GPIB read (``++read eoi``) ends there
``b"OFORMAT ASCII\\n"``  (nothing)                      readings as ASCII text
``b"FUNC DCV,0.1\\n"``   (nothing)                      DC volts; range in V: 0.1, 1, 10, 100, 1000
                                                        or ``AUTO``
``b"NPLC 10\\n"``        (nothing)                      integration time in power-line cycles
``b"AZERO ON\\n"``       (nothing)                      autozero every reading (``OFF``, ``ONCE``)
``b"NRDGS 1,AUTO\\n"``   (nothing)                      one reading per trigger
``b"TARM AUTO\\n"``      (nothing)                      always armed
``b"TRIG HOLD\\n"``      (nothing)                      no readings until triggered
``b"ERR?\\n"``           ``b"0\\r\\n"``                 error register: sum of the set bits (table
                                                        :data:`ERROR_BITS`); reading clears it
``b"ID?\\n"``            ``b"HP3458A\\r\\n"``           identification
``b"TRIG?\\n"``          ``b"4\\r\\n"``                 trigger event: 1 AUTO, 2 EXT, 3 SGL, 4 HOLD,
                                                        5 SYN, 7 LEVEL, 8 LINE
``b"NPLC?\\n"``          ``b"10\\r\\n"``                integration time in power-line cycles
``b"TRIG SGL\\n"``       ``b"-1.234567890E-01\\r\\n"``  one reading in V, then back to ``HOLD``
                         ``b" 9.500000123E-02\\r\\n"``  (sign ``-``, or a space for positive)
=======================  =============================  ============================================

``configure_dcv`` sends the first nine rows in that order and then one
``ERR?``: the register ORs every error since it was last read, so one query
covers the sequence. ``END ALWAYS`` comes right after ``PRESET NORM``, before
any query: without EOI a ``++read eoi`` would pass the answer on and then
keep the controller waiting for its full read timeout. The driver takes
``ERR?`` to clear the register, as ``ERRSTR?`` clears each bit it reports
(the bit meanings in :data:`ERROR_BITS` are to be checked against the
manual's ``ERR?`` table).

Triggering
~~~~~~~~~~
Between readings the trigger event is ``HOLD``. :meth:`HP3458A.read_voltage_v`
sends ``TRIG SGL``: the 3458A takes exactly one reading when the message
arrives and returns to ``HOLD``, and the reading waits in the output buffer
until the controller addresses the meter to talk. Two other ways start the
same single reading, for several meters at one instant:

- GPIB Group Execute Trigger (``PrologixGpib.trigger()``, or
  ``PrologixAdapter.trigger(22, 23)`` for several meters at once) while the
  event is ``HOLD``: taken as one single trigger, like ``TRIG SGL`` (assumed,
  not yet checked against the manual or our meters: confirm before relying
  on it for synchronous readings);
- ``trigger_event = "EXT"``: a reading on each falling TTL edge at the rear
  Ext Trig input (from a current source's trigger output, say);

then :meth:`HP3458A.fetch_voltage_v` collects the reading.

A reading takes NPLC / line frequency (twice that with ``AZERO ON``: the zero
is measured after each reading): 0.4 s at NPLC 10 and 50 Hz. The driver waits
that long on top of ``timeout``; the GPIB controller's own read timeout must
be longer too (Prologix: ``read_timeout_ms``, at most 3 s).

An overloaded input reads ±1.0E+38 and raises
:class:`~gausslab.hardware.shunt.InputOverload`.
"""

from __future__ import annotations

import math
import re

from gausslab.hardware.errors import InstrumentTimeout, MalformedResponse
from gausslab.hardware.scpi import TERMINATOR, ScpiInstrument, control, measurement
from gausslab.hardware.shunt import InputOverload
from gausslab.hardware.transport import Transport

#: DCV ranges in V (full scale; readings go to 120 % of it)
RANGES_V = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: the 3458A's NPLC limits
NPLC_LIMITS = (0.0, 1000.0)
AUTOZERO_MODES = ("ON", "OFF", "ONCE")
#: trigger events the driver sets, and the codes ``TRIG?`` answers
TRIGGER_EVENTS = {"AUTO": 1, "EXT": 2, "SGL": 3, "HOLD": 4, "SYN": 5}
_TRIGGER_NAMES = {1: "AUTO", 2: "EXT", 3: "SGL", 4: "HOLD", 5: "SYN", 7: "LEVEL", 8: "LINE"}
#: bits of the error register (``ERR?``) and their meanings (3458A manual, ERR? command)
ERROR_BITS = {
    1: "HARDWARE ERROR (see AUXERR?)",
    2: "CAL OR ACAL PROCESS ERROR",
    4: "TRIGGER TOO FAST",
    8: "SYNTAX ERROR",
    16: "UNKNOWN COMMAND RECEIVED",
    32: "UNKNOWN PARAMETER RECEIVED",
    64: "PARAMETER OUT OF RANGE",
    128: "REQUIRED PARAMETER MISSING",
    256: "PARAMETER IGNORED",
    512: "OUT OF CALIBRATION",
    1024: "AUTOCAL REQUIRED",
}
#: readings at or beyond this magnitude are the overload value (±1.0E+38)
OVERLOAD_V = 1e38
_READING = re.compile(r"[ +-]?\d\.\d+E[+-]\d{2,3}")


def describe_error_register(register: int) -> str:
    """The meanings of the set bits of an ``ERR?`` value, ``"; "``-separated."""
    names = [text for bit, text in ERROR_BITS.items() if register & bit]
    unknown = register & ~sum(ERROR_BITS)
    if unknown:
        names.append(f"UNDOCUMENTED BITS {unknown}")
    return "; ".join(names)


def _parse_trigger(response: str) -> str:
    name = _TRIGGER_NAMES.get(int(response))  # int() raises ValueError for junk
    if name is None:
        raise ValueError(response)
    return name


def _valid_trigger(meter: HP3458A, event: str) -> str:
    event = str(event).upper()
    if event not in TRIGGER_EVENTS:
        raise ValueError(f"{meter.name}: trigger event {event!r} not one of {list(TRIGGER_EVENTS)}")
    return event


class HP3458A(ScpiInstrument):
    """HP 3458A digital multimeter reading DC volts on demand.

    ``ScpiInstrument`` supplies the line exchange (command + LF out, one line
    back) and the ``control``/``measurement`` declarations; errors come from
    the HP-ML error register (``ERR?``), not an SCPI queue.

    Parameters
    ----------
    transport : a GPIB transport to the meter (e.g. ``PrologixGpib(adapter, 22)``).
    name : e.g. ``"3458A X"`` (used in messages).
    timeout : wall seconds to wait for each answer, on top of the reading time.
    line_frequency_hz : mains frequency in Hz (sets the reading time from NPLC).
    """

    def __init__(
        self,
        transport: Transport,
        *,
        name: str = "3458A",
        timeout: float = 2.0,
        line_frequency_hz: float = 50.0,
    ) -> None:
        if not line_frequency_hz > 0:
            raise ValueError(f"line_frequency_hz must be > 0 Hz, got {line_frequency_hz!r}")
        super().__init__(transport, name=name, timeout=timeout)
        self.line_frequency_hz = float(line_frequency_hz)
        #: duration of one reading in s, from the last :meth:`configure_dcv`
        self.reading_time_s = 0.0
        #: DCV range in V (or "AUTO") set by the last :meth:`configure_dcv`
        self.range_v: float | str | None = None

    id = measurement("ID?", "Get the identification (``HP3458A``).")

    nplc = measurement("NPLC?", "Get the integration time in power-line cycles.", get_process=float)

    trigger_event = control(
        "TRIG?",
        "TRIG {}",
        "Control the trigger event: AUTO, EXT, SGL, HOLD or SYN.",
        get_process=_parse_trigger,
        validator=_valid_trigger,
    )

    def next_error(self) -> tuple[int, str]:
        """Read and clear the error register: ``(0, "NO ERROR")`` or (sum of set bits, meanings)."""
        response = self.ask("ERR?")
        try:
            register = int(response)
        except ValueError:
            register = -1
        if register < 0:
            raise MalformedResponse(
                f"{self.name}: unexpected response {response!r} to 'ERR?'",
                response.encode("ascii"),
            )
        if register == 0:
            return 0, "NO ERROR"
        return register, describe_error_register(register)

    def configure_dcv(
        self, range_v: float | str = "AUTO", *, nplc: float = 10.0, autozero: str = "ON"
    ) -> None:
        """Set up DC volts with single triggered readings (``TRIG HOLD`` between them).

        Parameters
        ----------
        range_v : DCV range in V, one of 0.1, 1, 10, 100, 1000, or ``"AUTO"``.
        nplc : integration time in power-line cycles, 0 < nplc ≤ 1000.
        autozero : ``"ON"`` (a zero after each reading), ``"OFF"`` or ``"ONCE"``.

        Raises ``ValueError`` before sending anything for an invalid argument,
        :class:`~gausslab.hardware.errors.InstrumentRejected` when the meter
        reports an error.
        """
        range_text = _range_text(self.name, range_v)
        nplc = float(nplc)
        low, high = NPLC_LIMITS
        if not (math.isfinite(nplc) and low < nplc <= high):
            raise ValueError(f"{self.name}: nplc must be in ({low:g}, {high:g}], got {nplc!r}")
        autozero = str(autozero).upper()
        if autozero not in AUTOZERO_MODES:
            raise ValueError(f"{self.name}: autozero {autozero!r} not one of {AUTOZERO_MODES}")
        commands = [
            "PRESET NORM",
            "END ALWAYS",
            "OFORMAT ASCII",
            f"FUNC DCV,{range_text}",
            f"NPLC {nplc:g}",
            f"AZERO {autozero}",
            "NRDGS 1,AUTO",
            "TARM AUTO",
            "TRIG HOLD",
        ]
        for command in commands:
            self.write(command)
        self.check_errors(after="; ".join(commands))
        self.range_v = range_text if range_text == "AUTO" else float(range_text)
        zero_factor = 2.0 if autozero == "ON" else 1.0
        self.reading_time_s = nplc / self.line_frequency_hz * zero_factor

    def read_voltage_v(self) -> float:
        """Measure the DC voltage in V: one reading triggered now with ``TRIG SGL``."""
        self.transport.clear_input()
        self.write("TRIG SGL")
        return self._read_reading("TRIG SGL")

    def fetch_voltage_v(self) -> float:
        """Return the DC voltage in V of the reading a GET or an external trigger started."""
        return self._read_reading("the trigger")

    def _read_reading(self, after: str) -> float:
        timeout = self.timeout + self.reading_time_s
        try:
            line = self.transport.read_line(timeout, TERMINATOR)
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                f"{self.name}: no reading after {after!r} within {timeout:g} s"
                f" (received {exc.received!r})",
                exc.received,
            ) from exc
        return parse_reading(line, self.name)

    def close(self) -> None:
        """Release the transport."""
        self.transport.close()


def parse_reading(line: bytes, name: str = "3458A") -> float:
    """Parse one ASCII reading with its CR LF, e.g. ``b"-1.234567890E-01\\r\\n"``, into V."""
    text = line.decode("ascii", "replace")
    if not (text.endswith("\r\n") and _READING.fullmatch(text[:-2])):
        raise MalformedResponse(f"{name}: malformed reading {line!r}", line)
    value = float(text)
    if abs(value) >= OVERLOAD_V:
        raise InputOverload(f"{name}: input overload (reading {text.strip()})", value)
    return value


def _range_text(name: str, range_v: float | str) -> str:
    if isinstance(range_v, str):
        if range_v.upper() == "AUTO":
            return "AUTO"
        raise ValueError(f"{name}: range {range_v!r} is not a number of volts or 'AUTO'")
    for allowed in RANGES_V:
        if math.isclose(float(range_v), allowed):
            return f"{allowed:g}"
    raise ValueError(f"{name}: DCV range {range_v!r} V not one of {RANGES_V} or 'AUTO'")
