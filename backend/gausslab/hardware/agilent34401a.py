"""Driver for the HP/Agilent 34401A multimeter measuring DC voltage over RS-232 (SCPI).

Protocol (RS-232, 9600 baud, 8 data bits, no parity, 2 stop bits; commands end in LF)
------------------------------------------------------------------------------------
================================  ============================  ====================================
driver writes                     instrument answers            meaning
================================  ============================  ====================================
``b"SYST:REM\\n"``                (nothing)                     remote mode: required first on
                                                                RS-232 (a reading in local mode
                                                                gives +550)
``b"*RST\\n"``                    (nothing)                     reset (trigger source IMM, autozero
                                                                ON)
``b"*CLS\\n"``                    (nothing)                     clear the error queue
``b"CONF:VOLT:DC 0.1,1E-07\\n"``  (nothing)                     DC volts; range in V (0.1, 1, 10,
                                                                100, 1000; ``DEF,DEF``: auto),
                                                                resolution in V
``b"VOLT:DC:NPLC 10\\n"``         (nothing)                     integration time: 0.02, 0.2, 1, 10
                                                                or 100 power-line cycles
``b"TRIG:SOUR BUS\\n"``           (nothing)                     trigger on ``*TRG`` (``IMM``,
                                                                ``EXT``)
``b"SYST:ERR?\\n"``               ``b'+0,"No error"\\r\\n'``    pop the error queue (up to 20
                                                                entries), oldest first, e.g.
                                                                ``-113,"Undefined header"``
``b"*IDN?\\n"``                   ``b"HEWLETT-PACKARD,``        identification
                                  ``34401A,0,11-5-2\\r\\n"``
``b"INIT\\n"``                    (nothing)                     wait for a trigger
``b"*TRG\\n"``                    (nothing)                     the trigger: the reading starts now
``b"FETC?\\n"``                   ``b"+9.50000123E-02\\r\\n"``  the reading in V (waits until it is
                                                                done)
``b"READ?\\n"``                   ``b"+9.50000123E-02\\r\\n"``  INIT + FETC? (trigger source IMM
                                                                only; with BUS it is -214 "Trigger
                                                                deadlock")
================================  ============================  ====================================

On RS-232 the 34401A ends every answer with CR LF; the driver reads up to the
LF and drops the CR. An overloaded input reads ``+9.90000000E+37`` and raises
:class:`~gausslab.hardware.shunt.InputOverload`.

``configure_dcv`` sends ``SYST:REM``, ``*RST``, ``*CLS`` and then each setting
followed by ``SYST:ERR?`` (a set has no answer; the query proves the meter
heard and accepted it). ``CONF`` comes first because it resets the trigger
source to ``IMM``. The resolution sent with ``CONF`` is the one the NPLC
gives (range × 1e-4, 1e-5, 3e-6, 1e-6, 3e-7 for 0.02 … 100 PLC), so the two
settings agree.

:meth:`Agilent34401A.read_voltage_v` sends ``INIT``, ``*TRG``, ``FETC?``: the
reading is taken when ``*TRG`` arrives. For readings synchronised with other
instruments, :meth:`~Agilent34401A.arm` (``INIT``) first, trigger them all,
then :meth:`~Agilent34401A.fetch_voltage_v`. A reading takes NPLC / line
frequency, twice that with autozero (on after ``*RST``); the driver waits
that long on top of ``timeout``.

The meter's RS-232 port uses DTR/DSR handshaking: on a real port use a cable
that wires it, or keep commands slow (the meter may drop characters while
busy). Its factory setting is 9600 baud, no parity, 8 data bits.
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
#: integration times (power-line cycles) and the resolution each gives, as a fraction of range
RESOLUTION_PER_RANGE = {0.02: 1e-4, 0.2: 1e-5, 1.0: 3e-6, 10.0: 1e-6, 100.0: 3e-7}
TRIGGER_SOURCES = ("BUS", "IMM", "EXT")
#: readings at or beyond this magnitude are the overload value (+9.9E+37)
OVERLOAD_V = 9.9e37
_READING = re.compile(r"[+-]\d\.\d+E[+-]\d{2,3}")


def _valid_source(meter: Agilent34401A, source: str) -> str:
    source = str(source).upper()
    if source not in TRIGGER_SOURCES:
        raise ValueError(f"{meter.name}: trigger source {source!r} not one of {TRIGGER_SOURCES}")
    return source


def _parse_source(response: str) -> str:
    if response not in TRIGGER_SOURCES:
        raise ValueError(response)
    return response


class Agilent34401A(ScpiInstrument):
    """Agilent 34401A digital multimeter reading DC volts on demand over RS-232.

    Parameters
    ----------
    transport : the serial link.
    name : e.g. ``"34401A Y"`` (used in messages).
    timeout : wall seconds to wait for each answer, on top of the reading time.
    line_frequency_hz : mains frequency in Hz (sets the reading time from NPLC).
    """

    def __init__(
        self,
        transport: Transport,
        *,
        name: str = "34401A",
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

    id = measurement("*IDN?", "Get the identification string.")

    nplc = measurement(
        "VOLT:DC:NPLC?", "Get the integration time in power-line cycles.", get_process=float
    )

    trigger_source = control(
        "TRIG:SOUR?",
        "TRIG:SOUR {}",
        "Control the trigger source: BUS (``*TRG``), IMM or EXT.",
        get_process=_parse_source,
        validator=_valid_source,
    )

    def remote(self) -> None:
        """Put the meter in remote mode (``SYST:REM``): needed before anything else on RS-232."""
        self.write("SYST:REM")

    def configure_dcv(self, range_v: float | str = 10.0, *, nplc: float = 10.0) -> None:
        """Remote mode, reset, then DC volts on ``range_v`` with bus-triggered readings.

        Parameters
        ----------
        range_v : DCV range in V, one of 0.1, 1, 10, 100, 1000, or ``"AUTO"``.
        nplc : integration time in power-line cycles: 0.02, 0.2, 1, 10 or 100.

        Raises ``ValueError`` before sending anything for an invalid argument,
        :class:`~gausslab.hardware.errors.InstrumentRejected` when the meter
        reports an error.
        """
        nplc = float(nplc)
        if nplc not in RESOLUTION_PER_RANGE:
            raise ValueError(f"{self.name}: nplc {nplc!r} not one of {list(RESOLUTION_PER_RANGE)}")
        if isinstance(range_v, str) and range_v.upper() == "AUTO":
            conf, range_value = "CONF:VOLT:DC DEF,DEF", "AUTO"
        else:
            range_value = _range(self.name, range_v)
            resolution = range_value * RESOLUTION_PER_RANGE[nplc]
            conf = f"CONF:VOLT:DC {range_value:g},{resolution:.0E}"
        self.remote()
        self.write("*RST")
        self.write("*CLS")
        for command in (conf, f"VOLT:DC:NPLC {nplc:g}"):
            self.write(command)
            self.check_errors(after=command)
        self.trigger_source = "BUS"
        self.range_v = range_value
        self.reading_time_s = 2.0 * nplc / self.line_frequency_hz  # autozero: a zero each reading

    def arm(self) -> None:
        """Wait for a trigger (``INIT``); the reading memory is cleared."""
        self.write("INIT")

    def trigger(self) -> None:
        """Trigger the armed meter now (``*TRG``, trigger source BUS)."""
        self.write("*TRG")

    def fetch_voltage_v(self) -> float:
        """Return the DC voltage in V of the last triggered reading (``FETC?``)."""
        timeout = self.timeout + self.reading_time_s
        self.transport.clear_input()
        self.write("FETC?")
        try:
            line = self.transport.read_line(timeout, TERMINATOR)
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                f"{self.name}: no response to 'FETC?' within {timeout:g} s"
                f" (received {exc.received!r})",
                exc.received,
            ) from exc
        return parse_reading(line, self.name)

    def read_voltage_v(self) -> float:
        """Measure the DC voltage in V, triggered now (``INIT``, ``*TRG``, ``FETC?``)."""
        self.arm()
        self.trigger()
        return self.fetch_voltage_v()

    def close(self) -> None:
        """Release the transport."""
        self.transport.close()


def parse_reading(line: bytes, name: str = "34401A") -> float:
    """Parse one reading line, e.g. ``b"+9.50000123E-02\\r\\n"`` (CR optional), into V."""
    text = line.decode("ascii", "replace").removesuffix("\n").removesuffix("\r")
    if not _READING.fullmatch(text):
        raise MalformedResponse(f"{name}: malformed reading {line!r}", line)
    value = float(text)
    if abs(value) >= OVERLOAD_V:
        raise InputOverload(f"{name}: input overload (reading {text})", value)
    return value


def _range(name: str, range_v: float | str) -> float:
    try:
        value = float(range_v)
    except ValueError:
        value = math.nan
    for allowed in RANGES_V:
        if math.isclose(value, allowed):
            return allowed
    raise ValueError(f"{name}: DCV range {range_v!r} V not one of {RANGES_V} or 'AUTO'")
