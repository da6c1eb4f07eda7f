"""Emulated voltmeters measuring coil current as the voltage over a shunt.

- :class:`PrologixEmulator`: a Prologix GPIB-USB controller on a pty, routing
  to emulated GPIB instruments by address (bytes as in
  :mod:`gausslab.hardware.prologix`);
- :class:`HP3458AEmulator`: a 3458A on that GPIB bus (no pty of its own;
  HP-ML as in :mod:`gausslab.hardware.hp3458a`);
- :class:`Agilent34401AEmulator`: a 34401A on its own pty (RS-232 SCPI as in
  :mod:`gausslab.hardware.agilent34401a`).

Each meter reads ``world.current_a(axis, t) * shunt_ohm`` plus white noise of
``noise_v`` (standard deviation, V) at the simulated time ``t = clock.now()``
when its reading is triggered, and keeps ``(t, volts)`` of every reading in
``readings``. Beyond 120 % of the range a reading is the overload value.

Faults for tests (``emulator.fault = ...``):

- Prologix: ``"no_response"`` (ignores everything, like a hung adapter),
  ``"disconnect"`` (the USB cable pulled: the driver's open port fails with
  EIO on every read and write; clearing the fault plugs the adapter in again
  on a *new* ``port``, back at its factory settings, so the driver must open
  a new ``PrologixAdapter``);
- 3458A: ``"no_response"`` (off the bus: hears nothing, says nothing),
  ``"garbage"`` (every answer is junk);
- 34401A: ``"no_response"``, ``"garbage"``, ``"disconnect"`` (the RS-232
  cable: as for the Prologix, but the meter keeps its settings).

Bad commands set bits of the 3458A's error register (``ERR?``) and queue
errors in the 34401A's SCPI error queue (``SYST:ERR?``, at most 20).
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from collections.abc import Mapping
from datetime import datetime

import numpy as np

from gausslab.hardware.clock import Clock
from gausslab.hardware.prologix import ADDRESSES, ESC
from gausslab.sim.emulators import Faultable, _Emulator
from gausslab.sim.world import World

log = logging.getLogger(__name__)

CR, LF, PLUS = 0x0D, 0x0A, 0x2B
#: DCV ranges of both meters in V, and the over-range factor (readings to 120 % of range)
RANGES_V = (0.1, 1.0, 10.0, 100.0, 1000.0)
OVERRANGE = 1.2
GARBAGE = b"\xfe#?E+\r\n"
#: what the Prologix appends to a message for each ``++eos`` setting
_EOS_BYTES = {0: b"\r\n", 1: b"\r", 2: b"\n", 3: b""}
#: 3458A trigger events and the codes ``TRIG?`` answers
_TRIG_CODES = {"AUTO": 1, "EXT": 2, "SGL": 3, "HOLD": 4, "SYN": 5, "LEVEL": 7, "LINE": 8}


def _reading_v(
    world: World, clock: Clock, axis: str, shunt_ohm: float, noise_v: float, rng
) -> tuple[datetime, float]:
    t = clock.now()
    return t, world.current_a(axis, t) * shunt_ohm + noise_v * rng.normal()


def _select_range(value: float, requested: float | str) -> float | None:
    """The range in V a reading of ``value`` V falls on; None when it overloads."""
    if requested == "AUTO":
        fitting = [r for r in RANGES_V if abs(value) <= r * OVERRANGE]
        return fitting[0] if fitting else None
    return requested if abs(value) <= float(requested) * OVERRANGE else None


def _smallest_range(value: float) -> float | None:
    """The smallest range ≥ |value| V (how both meters take a number for a range)."""
    return next((r for r in RANGES_V if abs(value) <= r * (1 + 1e-9)), None)


# -- GPIB ---------------------------------------------------------------------------
class GpibDevice(Faultable):
    """An instrument on the emulated GPIB bus; the controller's thread calls it."""

    faults: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        self.name = name
        self._fault: str | None = None

    def listen(self, message: bytes) -> None:
        """Receive one message addressed to this device (with its terminator)."""

    def talk(self) -> tuple[bytes, bool] | None:
        """Bytes sent when addressed to talk and whether EOI came with the last; None: silent."""
        return None

    def trigger(self) -> None:
        """Group Execute Trigger."""

    def device_clear(self) -> None:
        """Selected Device Clear."""


class PrologixEmulator(_Emulator):
    """Prologix GPIB-USB controller on a pty with GPIB ``devices`` by primary address.

    ``received`` keeps the raw lines from the host (escapes included, with
    their CR/LF); ``bus`` keeps ``(address, message)`` for every message put on
    the GPIB bus, as the instrument received it (terminator appended per
    ``++eos``). Unknown ``++`` commands are ignored and kept in ``unknown``.
    An unescaped ``+`` inside data is dropped (an assumption: the manual only
    says it must be escaped, with CR, LF and ESC).
    """

    faults = ("no_response", "disconnect")
    VERSION = "Prologix GPIB-USB Controller version 6.107"

    def __init__(self, devices: Mapping[int, GpibDevice] | None = None, *, name: str = "prologix"):
        super().__init__(name)
        self.devices: dict[int, GpibDevice] = {}
        for address, device in (devices or {}).items():
            self.attach(address, device)
        self.received: deque[bytes] = deque(maxlen=1000)
        self.bus: deque[tuple[int, bytes]] = deque(maxlen=1000)
        self.unknown: list[str] = []
        self._raw = bytearray()
        self._escaped = False
        self.reset()

    def attach(self, address: int, device: GpibDevice) -> None:
        """Connect ``device`` at GPIB primary ``address``."""
        if address not in ADDRESSES:
            raise ValueError(f"GPIB address must be 0-30, got {address!r}")
        self.devices[address] = device

    def reset(self) -> None:
        """Factory settings (what ``++rst`` restores)."""
        self.settings = {
            "mode": 1,
            "addr": 0,
            "auto": 0,
            "eoi": 1,
            "eos": 0,
            "eot_enable": 0,
            "eot_char": 0,
            "read_tmo_ms": 500,
            "savecfg": 1,
        }

    # -- host side ---------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            if not self._plugged():
                self._stop.wait(0.02)
                continue
            data = self.pty.receive(timeout=0.05)
            if data and self.fault != "no_response":
                self.feed(data)

    def _on_unplug(self) -> None:
        # Without USB power the controller restarts: settings and half-received line are gone.
        self.reset()
        self._raw.clear()
        self._escaped = False

    def feed(self, data: bytes) -> None:
        """Process bytes from the host (the emulator thread calls this)."""
        for byte in data:
            self._raw.append(byte)
            if self._escaped:
                self._escaped = False
            elif byte == ESC:
                self._escaped = True
            elif byte in (CR, LF):
                line, self._raw = bytes(self._raw), bytearray()
                if len(line) > 1:  # not the LF of a CR LF
                    self.received.append(line)
                    self._line(line[:-1])

    def _line(self, line: bytes) -> None:
        if line.startswith(b"++"):
            self._command(line[2:].decode("ascii", "replace"))
        else:
            self._data(_unescape(line))

    def _reply(self, text: str) -> None:
        self.pty.send(text.encode("ascii") + b"\r\n")

    def _command(self, text: str) -> None:
        name, *args = text.split() or [""]
        name = name.lower()
        if name in self.settings and name != "addr":
            if not args:
                self._reply(str(self.settings[name]))
            elif args[0].isdigit():
                self.settings[name] = int(args[0])
        elif name == "addr":
            if not args:
                self._reply(str(self.settings["addr"]))
            elif args[0].isdigit() and int(args[0]) in ADDRESSES:
                self.settings["addr"] = int(args[0])
        elif name == "ver":
            self._reply(self.VERSION)
        elif name == "read":
            self._gpib_read(args[0].lower() if args else "")
        elif name == "trg":
            addresses = [int(a) for a in args if a.isdigit()] or [self.settings["addr"]]
            for address in addresses:
                if address in self.devices:
                    self.devices[address].trigger()
        elif name == "clr":
            device = self.devices.get(self.settings["addr"])
            if device is not None:
                device.device_clear()
        elif name == "rst":
            self.reset()
        elif name in ("ifc", "loc", "llo"):
            pass
        else:
            self.unknown.append(text)

    def _data(self, data: bytes) -> None:
        if self.settings["mode"] != 1:
            return
        address = self.settings["addr"]
        message = data + _EOS_BYTES.get(self.settings["eos"], b"")
        self.bus.append((address, message))
        device = self.devices.get(address)
        if device is not None:
            device.listen(message)
        if self.settings["auto"]:
            self._gpib_read("eoi")

    def _gpib_read(self, until: str) -> None:
        device = self.devices.get(self.settings["addr"])
        answer = device.talk() if device is not None else None
        wait_s = self.settings["read_tmo_ms"] / 1000
        if answer is None:
            self._stop.wait(wait_s)  # the controller waits for a first byte, then gives up
            return
        data, eoi = answer
        if eoi and self.settings["eot_enable"]:
            data += bytes([self.settings["eot_char"]])
        self.pty.send(data)
        if until == "eoi" and not eoi:
            self._stop.wait(wait_s)  # waits for an EOI that does not come


def _unescape(line: bytes) -> bytes:
    out = bytearray()
    escaped = False
    for byte in line:
        if escaped:
            out.append(byte)
            escaped = False
        elif byte == ESC:
            escaped = True
        elif byte != PLUS:  # an unescaped '+' inside data is dropped
            out.append(byte)
    return bytes(out)


class HP3458AEmulator(GpibDevice):
    """HP 3458A on the emulated GPIB bus, measuring DC volts over the shunt of coil ``axis``.

    Parameters
    ----------
    world : the physics model; the meter reads ``world.current_a(axis, t) * shunt_ohm``.
    clock : simulated time of each reading.
    axis : "X", "Y" or "Z".
    shunt_ohm : the true shunt resistance in Ω.
    noise_v : white noise of each reading (standard deviation) in V.
    seed : seeds the noise.

    HP-ML subset: ``PRESET [NORM]``, ``RESET``, ``END OFF|ON|ALWAYS``, ``OFORMAT
    ASCII``, ``FUNC DCV[,range]``, ``DCV [range]``, ``RANGE r|AUTO``, ``NPLC n``,
    ``NPLC?``, ``AZERO ON|OFF|ONCE``, ``NRDGS n[,AUTO]``, ``TARM ev``, ``TRIG ev``,
    ``TRIG?``, ``ID?``, ``ERR?``; ``BEEP``, ``DISP``, ``NDIG``, ``MEM``, ``MATH``,
    ``FIXEDZ``, ``DELAY``, ``LFREQ`` are accepted and ignored; ``;`` separates
    commands. After ``PRESET`` the trigger event is ``SYN`` (a reading whenever
    the meter is addressed to talk) and ``END`` is ``OFF`` (no EOI), so a
    driver must set both. One output buffer: a new answer replaces an unread
    one. A GET, ``TRIG SGL`` or (with ``TRIG EXT``) :meth:`external_trigger`
    takes one reading.
    """

    faults = ("no_response", "garbage")
    _ARM_EVENTS = ("AUTO", "EXT", "SGL", "HOLD", "SYN")
    _IGNORED = ("BEEP", "DISP", "NDIG", "MEM", "MATH", "FIXEDZ", "DELAY", "LFREQ")
    # error register bits
    _SYNTAX, _UNKNOWN_COMMAND, _UNKNOWN_PARAMETER = 8, 16, 32
    _OUT_OF_RANGE, _MISSING, _IGNORED_PARAMETER = 64, 128, 256

    def __init__(
        self,
        world: World,
        clock: Clock,
        axis: str,
        *,
        shunt_ohm: float = 0.1,
        noise_v: float = 0.5e-6,
        seed: int = 0,
    ) -> None:
        super().__init__(f"3458A {axis}")
        self.world = world
        self.clock = clock
        self.axis = axis
        self.shunt_ohm = shunt_ohm
        self.noise_v = noise_v
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self.received: deque[bytes] = deque(maxlen=1000)  #: messages heard on the bus
        self.readings: deque[tuple[datetime, float]] = deque(maxlen=1000)
        self.error_register = 0
        self._output: bytes | None = None
        self._preset()

    def _preset(self) -> None:
        self.range: float | str = "AUTO"
        self.nplc = 1.0
        self.azero = "ON"
        self.trig = "SYN"
        self.tarm = "AUTO"
        self.end = "OFF"
        self.oformat = "ASCII"
        self._output = None

    # -- bus -------------------------------------------------------------------------
    def listen(self, message: bytes) -> None:
        with self._lock:
            if self.fault == "no_response":
                return
            self.received.append(message)
            text = message.decode("ascii", "replace").strip()
            for command in text.split(";"):
                if command.strip():
                    self._execute(command.strip())

    def talk(self) -> tuple[bytes, bool] | None:
        with self._lock:
            if self.fault == "no_response":
                return None
            if self._output is None and self.trig in ("AUTO", "SYN") and self.tarm == "AUTO":
                self._take_reading()
            if self._output is None:
                return None
            data, self._output = self._output, None
            if self.fault == "garbage":
                data = GARBAGE
            return data, self.end in ("ON", "ALWAYS")

    def trigger(self) -> None:
        with self._lock:
            if self.fault != "no_response" and self.tarm == "AUTO":
                self._take_reading()

    def device_clear(self) -> None:
        with self._lock:
            self._output = None

    def external_trigger(self) -> None:
        """A falling edge at the Ext Trig input: one reading when the trigger event is EXT."""
        with self._lock:
            if self.trig == "EXT" and self.tarm == "AUTO":
                self._take_reading()

    # -- HP-ML -----------------------------------------------------------------------
    def _take_reading(self) -> None:
        t, value = _reading_v(
            self.world, self.clock, self.axis, self.shunt_ohm, self.noise_v, self._rng
        )
        self.readings.append((t, value))
        if _select_range(value, self.range) is None:
            value = 1.0e38
        self._output = f"{value: .9E}\r\n".encode("ascii")

    def _answer(self, text: str) -> None:
        self._output = text.encode("ascii") + b"\r\n"

    def _execute(self, command: str) -> None:
        header, _, rest = command.partition(" ")
        header = header.upper()
        params = [p.strip().upper() for p in rest.split(",")] if rest.strip() else []
        if header in ("PRESET", "RESET"):
            if params and params[0] not in ("NORM", "FAST", "DIG"):
                self.error_register |= self._UNKNOWN_PARAMETER
            self._preset()
        elif header == "ID?":
            self._answer("HP3458A")
        elif header == "ERR?":
            self._answer(str(self.error_register))
            self.error_register = 0
        elif header == "END":
            self._choice(params, ("OFF", "ON", "ALWAYS"), "end")
        elif header == "OFORMAT":
            self._choice(params, ("ASCII",), "oformat")  # binary formats not emulated
        elif header in ("FUNC", "DCV"):
            if header == "FUNC":
                if not params:
                    self.error_register |= self._MISSING
                    return
                if params[0] != "DCV":  # only DC volts is emulated
                    self.error_register |= self._UNKNOWN_PARAMETER
                    return
                params = params[1:]
            if params:
                self._set_range(params[0])
        elif header == "RANGE":
            if params:
                self._set_range(params[0])
            else:
                self.error_register |= self._MISSING
        elif header == "NPLC":
            value = self._number(params)
            if value is not None:
                if 0 <= value <= 1000:
                    self.nplc = value
                else:
                    self.error_register |= self._OUT_OF_RANGE
        elif header == "NPLC?":
            self._answer(f"{self.nplc:g}")
        elif header == "AZERO":
            params = [{"1": "ON", "0": "OFF", "2": "ONCE"}.get(p, p) for p in params]
            self._choice(params, ("ON", "OFF", "ONCE"), "azero")
        elif header == "NRDGS":
            count = self._number(params[:1])
            if count is not None and count != 1:
                self.error_register |= self._IGNORED_PARAMETER  # only one reading per trigger
        elif header == "TARM":
            self._choice(params[:1], self._ARM_EVENTS, "tarm")
        elif header == "TRIG":
            if self._choice(params[:1], tuple(_TRIG_CODES), "trig") and self.trig == "SGL":
                if self.tarm == "AUTO":
                    self._take_reading()
                self.trig = "HOLD"
        elif header == "TRIG?":
            self._answer(str(_TRIG_CODES[self.trig]))
        elif header in self._IGNORED:
            pass
        elif not header.replace("?", "").isalpha():
            self.error_register |= self._SYNTAX
        else:
            self.error_register |= self._UNKNOWN_COMMAND

    def _choice(self, params: list[str], allowed: tuple[str, ...], attribute: str) -> bool:
        if not params:
            self.error_register |= self._MISSING
            return False
        if params[0] not in allowed:
            self.error_register |= self._UNKNOWN_PARAMETER
            return False
        setattr(self, attribute, params[0])
        return True

    def _number(self, params: list[str]) -> float | None:
        if not params:
            self.error_register |= self._MISSING
            return None
        try:
            value = float(params[0])
        except ValueError:
            self.error_register |= self._UNKNOWN_PARAMETER
            return None
        if not math.isfinite(value):
            self.error_register |= self._UNKNOWN_PARAMETER
            return None
        return value

    def _set_range(self, text: str) -> None:
        if text == "AUTO":
            self.range = "AUTO"
            return
        value = self._number([text])
        if value is None:
            return
        selected = _smallest_range(value)
        if selected is None:
            self.error_register |= self._OUT_OF_RANGE
        else:
            self.range = selected


# -- RS-232 SCPI -----------------------------------------------------------------------
_LONG_TO_SHORT = {
    "CONFIGURE": "CONF",
    "VOLTAGE": "VOLT",
    "TRIGGER": "TRIG",
    "SOURCE": "SOUR",
    "INITIATE": "INIT",
    "IMMEDIATE": "IMM",
    "FETCH": "FETC",
    "SYSTEM": "SYST",
    "ERROR": "ERR",
    "REMOTE": "REM",
    "LOCAL": "LOC",
    "MEASURE": "MEAS",
    "SENSE": "SENS",
    "EXTERNAL": "EXT",
    "NPLCYCLES": "NPLC",
}
# optional nodes: the forms without them mean the same
_SYNONYMS = {
    "INIT:IMM": "INIT",
    "CONF:VOLT": "CONF:VOLT:DC",
    "MEAS:VOLT?": "MEAS:VOLT:DC?",
    "VOLT:NPLC": "VOLT:DC:NPLC",
    "VOLT:NPLC?": "VOLT:DC:NPLC?",
}


def scpi_header(header: str) -> str:
    """The short form of an SCPI header: ``"CONFigure:VOLTage:DC"`` → ``"CONF:VOLT:DC"``."""
    header = header.upper().lstrip(":")
    query = header.endswith("?")
    nodes = [_LONG_TO_SHORT.get(node, node) for node in header.rstrip("?").split(":")]
    if nodes and nodes[0] == "SENS":
        nodes = nodes[1:]
    short = ":".join(nodes) + ("?" if query else "")
    return _SYNONYMS.get(short, short)


class Agilent34401AEmulator(_Emulator):
    """Agilent 34401A on RS-232, measuring DC volts over the shunt of coil ``axis``.

    Parameters as :class:`HP3458AEmulator` (``shunt_ohm`` default 1 Ω).

    Until ``SYST:REM`` the meter is in local mode: ``INIT``, ``*TRG``, ``FETC?``,
    ``READ?`` and ``MEAS?`` are refused with ``+550,"Command not allowed in
    local"``. ``READ?`` with trigger source BUS is ``-214,"Trigger deadlock"``;
    ``*TRG`` when not waiting for a bus trigger is ``-211,"Trigger ignored"``;
    ``INIT`` while waiting is ``-213,"Init ignored"``; ``FETC?`` with no reading
    taken is ``-230,"Data stale"``, and while waiting for an external trigger it
    is answered once the reading is taken. Answers end in CR LF.
    """

    faults = ("no_response", "garbage", "disconnect")
    IDN = "HEWLETT-PACKARD,34401A,0,11-5-2"
    NPLCS = (0.02, 0.2, 1.0, 10.0, 100.0)
    _LOCAL_REFUSED = ("INIT", "*TRG", "FETC?", "READ?", "MEAS:VOLT:DC?")

    def __init__(
        self,
        world: World,
        clock: Clock,
        axis: str,
        *,
        shunt_ohm: float = 1.0,
        noise_v: float = 0.5e-6,
        seed: int = 0,
    ) -> None:
        super().__init__(f"34401A {axis}")
        self.world = world
        self.clock = clock
        self.axis = axis
        self.shunt_ohm = shunt_ohm
        self.noise_v = noise_v
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self.remote = False
        self.errors: deque[str] = deque()
        self.received: deque[bytes] = deque(maxlen=1000)  #: command lines received
        self.readings: deque[tuple[datetime, float]] = deque(maxlen=1000)
        self._reset()

    def _reset(self) -> None:
        self.range: float | str = "AUTO"
        self.nplc = 10.0
        self.trigger_source = "IMM"
        self.waiting = False  #: in the wait-for-trigger state
        self._memory: list[str] = []  # formatted readings since INIT
        self._fetch_pending = False

    def _error(self, entry: str) -> None:
        if len(self.errors) >= 20:
            self.errors[-1] = '-350,"Too many errors"'
        else:
            self.errors.append(entry)

    def _take_reading(self) -> str:
        t, value = _reading_v(
            self.world, self.clock, self.axis, self.shunt_ohm, self.noise_v, self._rng
        )
        self.readings.append((t, value))
        if _select_range(value, self.range) is None:
            value = 9.9e37
        self.waiting = False
        text = f"{value:+.8E}"
        self._memory = [text]
        return text

    def external_trigger(self) -> bytes | None:
        """A pulse at the Ext Trig input: one reading when waiting with trigger source EXT."""
        with self._lock:
            if not (self.waiting and self.trigger_source == "EXT"):
                return None
            reading = self._take_reading()
            if self._fetch_pending:
                self._fetch_pending = False
                response = self._encode(reading)
                self.pty.send(response)
                return response
            return None

    def _encode(self, response: str) -> bytes:
        if self.fault == "garbage":
            return GARBAGE
        return response.encode("ascii") + b"\r\n"

    def handle(self, line: bytes) -> bytes | None:
        """Execute one command line (without LF); return the answer bytes or None."""
        with self._lock:
            response = self._execute(line.decode("ascii", "replace").strip())
            return None if response is None else self._encode(response)

    def _execute(self, text: str) -> str | None:
        header_text, _, argument = text.partition(" ")
        header = scpi_header(header_text)
        args = [a.strip().upper() for a in argument.split(",")] if argument.strip() else []
        if header in self._LOCAL_REFUSED and not self.remote:
            self._error('+550,"Command not allowed in local"')
            return None
        if header in ("SYST:REM", "SYST:RWL"):
            self.remote = True
        elif header == "SYST:LOC":
            self.remote = False
        elif header == "*IDN?":
            return self.IDN
        elif header == "*RST":
            self._reset()
        elif header == "*CLS":
            self.errors.clear()
        elif header == "SYST:ERR?":
            return self.errors.popleft() if self.errors else '+0,"No error"'
        elif header == "CONF:VOLT:DC":
            self._configure(args)
        elif header == "VOLT:DC:NPLC":
            self._set_nplc(args)
        elif header == "VOLT:DC:NPLC?":
            return f"{self.nplc:+.8E}"
        elif header == "TRIG:SOUR":
            source = {"IMMEDIATE": "IMM", "EXTERNAL": "EXT"}.get(args[0], args[0]) if args else ""
            if source in ("BUS", "IMM", "EXT"):
                self.trigger_source = source
            else:
                self._error('-224,"Illegal parameter value"')
        elif header == "TRIG:SOUR?":
            return self.trigger_source
        elif header == "INIT":
            self._init()
        elif header == "*TRG":
            if self.waiting and self.trigger_source == "BUS":
                self._take_reading()
            else:
                self._error('-211,"Trigger ignored"')
        elif header == "FETC?":
            return self._fetch()
        elif header in ("READ?", "MEAS:VOLT:DC?"):
            if header == "MEAS:VOLT:DC?" and not self._configure(args):
                return None
            if self.trigger_source == "BUS":
                self._error('-214,"Trigger deadlock"')
                return None
            self._init()
            return self._fetch()
        else:
            self._error('-113,"Undefined header"')
        return None

    def _configure(self, args: list[str]) -> bool:
        range_text = args[0] if args else "DEF"
        if range_text in ("DEF", "AUTO"):
            selected: float | str | None = "AUTO"
        elif range_text == "MIN":
            selected = RANGES_V[0]
        elif range_text == "MAX":
            selected = RANGES_V[-1]
        else:
            try:
                selected = _smallest_range(float(range_text))
            except ValueError:
                self._error('-104,"Data type error"')
                return False
        if selected is None:
            self._error('-222,"Data out of range"')
            return False
        if len(args) > 1 and args[1] not in ("DEF", "MIN", "MAX"):
            try:
                float(args[1])
            except ValueError:
                self._error('-104,"Data type error"')
                return False
        # CONFigure presets the trigger system: source IMM, no reading pending.
        self.range = selected
        self.trigger_source = "IMM"
        self.waiting = False
        self._memory = []
        return True

    def _set_nplc(self, args: list[str]) -> None:
        if not args:
            self._error('-109,"Missing parameter"')
            return
        text = {"MIN": str(self.NPLCS[0]), "MAX": str(self.NPLCS[-1])}.get(args[0], args[0])
        try:
            value = float(text)
        except ValueError:
            self._error('-104,"Data type error"')
            return
        if not self.NPLCS[0] <= value <= self.NPLCS[-1]:
            self._error('-222,"Data out of range"')
            return
        self.nplc = next(n for n in self.NPLCS if value <= n * (1 + 1e-9))  # rounds up

    def _init(self) -> None:
        if self.waiting:
            self._error('-213,"Init ignored"')
            return
        self._memory = []
        self.waiting = True
        if self.trigger_source == "IMM":
            self._take_reading()

    def _fetch(self) -> str | None:
        if self._memory:
            return ",".join(self._memory)
        if self.waiting and self.trigger_source == "EXT":
            self._fetch_pending = True
            return None
        self._error('-230,"Data stale"')
        return None

    def _run(self) -> None:
        pending = b""
        while not self._stop.is_set():
            if not self._plugged():
                pending = b""
                self._stop.wait(0.02)
                continue
            pending += self.pty.receive(timeout=0.05)
            *lines, pending = pending.split(b"\n")
            for line in lines:
                if self.fault == "no_response":
                    continue
                self.received.append(line + b"\n")
                response = self.handle(line.rstrip(b"\r"))
                if response is not None:
                    self.pty.send(response)
