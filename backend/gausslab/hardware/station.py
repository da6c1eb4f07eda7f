"""A station: the instruments wired to one lab PC, opened from a JSON descriptor.

Descriptor (written by the virtual lab, or by hand for real hardware)::

    {
      "name": "sim",
      "clock": {"epoch_wall": 1772326800.0, "epoch_sim": "2026-03-01T01:00:00.000000Z",
                "acceleration": 200.0},
      "magnetometer": {"driver": "gsm19", "port": "/dev/pts/7", "baudrate": 9600,
                       "cycle_s": 3.0, "mode": "continuous"},
      "current_sources": {
        "X": {"driver": "scpi", "port": "/dev/pts/8", "baudrate": 9600,
              "max_current_a": 2.0, "timeout_s": 3.0},
        "Y": {"driver": "modbus", "host": "127.0.0.1", "port": 5020, "device_id": 1,
              "max_current_a": 2.0, "watchdog_s": 2.0, "timeout_s": 1.0},
        "Z": {"driver": "modbus", "serial_port": "/dev/ttyUSB2", "baudrate": 19200,
              "parity": "E", "device_id": 3, "max_current_a": 2.0, "watchdog_s": 2.0}
      },
      "ammeters": {
        "X": {"voltmeter": {"driver": "34401a", "port": "/dev/pts/9"},
              "shunt_ohm": 1.0, "u_shunt_ohm": 1.0e-5},
        "Y": {"voltmeter": {"driver": "3458a", "port": "/dev/pts/10", "gpib_address": 22},
              "shunt_ohm": 1.0, "u_shunt_ohm": 1.0e-5},
        "Z": {"voltmeter": {"driver": "3458a", "port": "/dev/pts/10", "gpib_address": 23},
              "shunt_ohm": 1.0, "u_shunt_ohm": 1.0e-5}
      },
      "fluxgate": {"driver": "fluxgate", "port": "/dev/pts/11", "rate_hz": 10.0}
    }

``clock`` omitted or ``{"kind": "real"}`` means the computer's UTC clock.

- ``magnetometer`` (GSM-19): ``baudrate`` (9600), ``cycle_s`` (3.0), ``mode``
  (``"continuous"``: the instrument streams; ``"triggered"``: one reading per trigger).
- ``current_sources``, per coil axis: ``"driver": "scpi"`` on a serial ``port``
  (``baudrate`` 9600, ``timeout_s`` 3.0 wall seconds per answer), or ``"driver":
  "modbus"`` over Modbus TCP (``host``, ``port`` 502) or RTU (``serial_port``,
  ``baudrate`` 19200, ``parity`` "E"), with ``device_id`` (1), ``watchdog_s`` (2.0
  wall seconds; 0 off, null leaves the device's setting) and ``timeout_s`` (1.0).
  ``max_current_a``, the software limit, is required for both.
- ``ammeters`` (optional), per axis with a current source: the current measured as
  the voltage over a shunt of ``shunt_ohm`` with standard uncertainty
  ``u_shunt_ohm`` (both from the shunt's certificate). The ``voltmeter`` is a
  ``"34401a"`` on its own serial ``port`` (``baudrate`` 9600) or a ``"3458a"`` at
  ``gpib_address`` behind the Prologix GPIB-USB controller on ``port``; 3458As
  naming the same port share that controller. Both take ``range_v`` (default the
  smallest DCV range holding ``max_current_a`` × ``shunt_ohm``), ``nplc`` (10),
  ``line_frequency_hz`` (50) and ``timeout_s`` (2.0).
- ``fluxgate`` (optional): the magnetometer under test, streaming on ``port``
  (``baudrate`` 9600) at ``rate_hz`` (10.0) samples per station second.

A serial port belongs to one instrument, except the Prologix port of several 3458As.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, Self, TypeVar

from gausslab.hardware.agilent34401a import RANGES_V, Agilent34401A
from gausslab.hardware.clock import AcceleratedClock, Clock, RealClock
from gausslab.hardware.current_source import ScpiCurrentSource
from gausslab.hardware.fluxgate import Fluxgate
from gausslab.hardware.gsm19 import GSM19, MODES
from gausslab.hardware.hp3458a import HP3458A
from gausslab.hardware.modbus_current_source import ModbusCurrentSource, modbus_client
from gausslab.hardware.prologix import ADDRESSES, READ_TIMEOUT_MS, PrologixAdapter, PrologixGpib
from gausslab.hardware.shunt import ShuntAmmeter
from gausslab.hardware.transport import SerialTransport

log = logging.getLogger(__name__)

AXES = ("X", "Y", "Z")
CURRENT_SOURCE_DRIVERS = ("scpi", "modbus")
VOLTMETER_DRIVERS = ("34401a", "3458a")
MODBUS_PARITIES = ("E", "O", "N")

#: a coil current source: the SCPI and Modbus drivers offer the same surface
CurrentSource = ScpiCurrentSource | ModbusCurrentSource


class _Closable(Protocol):
    def close(self) -> None: ...


_C = TypeVar("_C", bound=_Closable)


# -- reading the descriptor ------------------------------------------------------------
def _clock_from(section: Mapping[str, Any] | None) -> Clock:
    if section is None or section.get("kind") == "real":
        return RealClock()
    return AcceleratedClock.from_dict(section)


def _require(section: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in section:
        raise ValueError(f"station descriptor: {where} lacks {key!r}")
    return section[key]


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        # A bad descriptor is a ValueError whatever is wrong with it (the contract).
        message = f"station descriptor: {where} must be an object, got {value!r}"
        raise ValueError(message)  # noqa: TRY004
    return value


def _check_driver(section: Mapping[str, Any], expected: tuple[str, ...], where: str) -> str:
    driver = _require(section, "driver", where)
    if driver not in expected:
        choices = " or ".join(repr(e) for e in expected)
        raise ValueError(f"station descriptor: {where} driver {driver!r} unknown (use {choices})")
    return driver


def _number(
    section: Mapping[str, Any],
    key: str,
    where: str,
    default: float | None = None,
    *,
    minimum: float = 0.0,
    inclusive: bool = False,
) -> float:
    """``section[key]`` (or ``default`` when given and the key is absent) as a finite float
    above ``minimum`` (or at least it, when ``inclusive``)."""
    value = _require(section, key, where) if default is None or key in section else default
    valid = isinstance(value, int | float) and not isinstance(value, bool)
    if valid and math.isfinite(value) and (value >= minimum if inclusive else value > minimum):
        return float(value)
    bound = f"{'≥' if inclusive else '>'} {minimum:g}"
    raise ValueError(f"station descriptor: {where} {key!r} must be a number {bound}, got {value!r}")


def _integer(
    section: Mapping[str, Any], key: str, where: str, default: int | None, allowed: range
) -> int:
    value = _require(section, key, where) if default is None or key in section else default
    if isinstance(value, int) and not isinstance(value, bool) and value in allowed:
        return value
    raise ValueError(
        f"station descriptor: {where} {key!r} must be an integer"
        f" {allowed.start}-{allowed.stop - 1}, got {value!r}"
    )


def _default_range_v(max_voltage_v: float, where: str) -> float:
    """The smallest DCV range holding ``max_voltage_v`` (the largest voltage over the shunt).

    The 34401A and the 3458A have the same DCV ranges.
    """
    for range_v in RANGES_V:
        if max_voltage_v <= range_v:
            return range_v
    raise ValueError(
        f"station descriptor: {where}: max_current_a × shunt_ohm = {max_voltage_v:g} V"
        f" exceeds the largest DCV range ({RANGES_V[-1]:g} V)"
    )


# -- opening ----------------------------------------------------------------------------
class _Opening:
    """What is opened while a descriptor is being opened, to close it all if one fails."""

    def __init__(self, clock: Clock, prologix_timeouts_ms: Mapping[str, int]) -> None:
        self.clock = clock
        self.prologix_timeouts_ms = prologix_timeouts_ms
        self.adapters: dict[str, PrologixAdapter] = {}
        self.opened: list[_Closable] = []

    def track(self, thing: _C) -> _C:
        self.opened.append(thing)
        return thing

    def serial(self, port: str, baudrate: int, name: str) -> SerialTransport:
        return self.track(SerialTransport(port, baudrate, name=name))

    def gpib(self, port: str, address: int) -> PrologixGpib:
        """A GPIB transport to ``address`` behind the (shared) Prologix controller on ``port``."""
        if port not in self.adapters:
            self.adapters[port] = self.track(
                PrologixAdapter(
                    SerialTransport(port, name="Prologix GPIB adapter"),
                    read_timeout_ms=self.prologix_timeouts_ms[port],
                    name=f"Prologix {port}",
                )
            )
        return self.track(PrologixGpib(self.adapters[port], address))

    def close_all(self) -> None:
        for thing in reversed(self.opened):
            _close_quietly(thing)


def _magnetometer(section: Mapping[str, Any]) -> Callable[[_Opening], GSM19]:
    where = "magnetometer"
    _check_driver(section, ("gsm19",), where)
    port = _require(section, "port", where)
    baudrate = _integer(section, "baudrate", where, 9600, range(1, 10_000_001))
    cycle_s = _number(section, "cycle_s", where, 3.0)
    mode = section.get("mode", "continuous")
    if mode not in MODES:
        raise ValueError(f"station descriptor: {where} mode {mode!r} unknown (use one of {MODES})")

    def open_(opening: _Opening) -> GSM19:
        transport = opening.serial(port, baudrate, "GSM-19")
        return GSM19(transport, opening.clock, cycle_s=cycle_s, mode=mode)

    return open_


def _current_source(axis: str, section: Mapping[str, Any]) -> Callable[[_Opening], CurrentSource]:
    where = f"current source {axis}"
    driver = _check_driver(section, CURRENT_SOURCE_DRIVERS, where)
    max_current_a = _number(section, "max_current_a", where)
    name = f"current source {axis}"
    if driver == "scpi":
        port = _require(section, "port", where)
        baudrate = _integer(section, "baudrate", where, 9600, range(1, 10_000_001))
        timeout_s = _number(section, "timeout_s", where, 3.0)

        def open_scpi(opening: _Opening) -> ScpiCurrentSource:
            transport = opening.serial(port, baudrate, name)
            return ScpiCurrentSource(
                transport, max_current_a=max_current_a, name=name, timeout=timeout_s
            )

        return open_scpi

    if ("host" in section) == ("serial_port" in section):
        raise ValueError(
            f"station descriptor: {where} needs exactly one of 'host' (Modbus TCP)"
            " and 'serial_port' (Modbus RTU)"
        )
    link: dict[str, Any]
    if "host" in section:
        port = _integer(section, "port", where, 502, range(1, 65536))
        link = {"host": section["host"], "port": port}
    else:
        parity = section.get("parity", "E")
        if parity not in MODBUS_PARITIES:
            raise ValueError(
                f"station descriptor: {where} parity {parity!r} unknown (use one of"
                f" {MODBUS_PARITIES})"
            )
        link = {
            "serial_port": section["serial_port"],
            "baudrate": _integer(section, "baudrate", where, 19200, range(1, 10_000_001)),
            "parity": parity,
        }
    timeout_s = _number(section, "timeout_s", where, 1.0)
    device_id = _integer(section, "device_id", where, 1, range(248))
    watchdog_s: float | None = None
    if section.get("watchdog_s", 2.0) is not None:
        watchdog_s = _number(section, "watchdog_s", where, 2.0, inclusive=True)

    def open_modbus(opening: _Opening) -> ModbusCurrentSource:
        # The source owns its client (and closes it if setting up the device fails).
        client = modbus_client(**link, timeout_s=timeout_s)
        return opening.track(
            ModbusCurrentSource(
                client,
                max_current_a=max_current_a,
                device_id=device_id,
                name=name,
                watchdog_s=watchdog_s,
            )
        )

    return open_modbus


def _ammeter(
    axis: str, section: Mapping[str, Any], max_current_a: float
) -> Callable[[_Opening], ShuntAmmeter]:
    where = f"ammeter {axis}"
    shunt_ohm = _number(section, "shunt_ohm", where)
    u_shunt_ohm = _number(section, "u_shunt_ohm", where, inclusive=True)
    meter = _mapping(_require(section, "voltmeter", where), f"{where} voltmeter")
    where = f"{where} voltmeter"
    driver = _check_driver(meter, VOLTMETER_DRIVERS, where)
    port = _require(meter, "port", where)
    timeout_s = _number(meter, "timeout_s", where, 2.0)
    line_frequency_hz = _number(meter, "line_frequency_hz", where, 50.0)
    nplc = _number(meter, "nplc", where, 10.0)
    range_v = meter.get("range_v")
    if range_v is None:
        range_v = _default_range_v(max_current_a * shunt_ohm, where)
    address = baudrate = 0
    if driver == "3458a":
        address = _integer(meter, "gpib_address", where, None, ADDRESSES)
    else:
        baudrate = _integer(meter, "baudrate", where, 9600, range(1, 10_000_001))

    def open_(opening: _Opening) -> ShuntAmmeter:
        voltmeter: HP3458A | Agilent34401A
        if driver == "3458a":
            transport = opening.gpib(port, address)
            voltmeter = HP3458A(
                transport,
                name=f"3458A {axis}",
                timeout=timeout_s,
                line_frequency_hz=line_frequency_hz,
            )
        else:
            voltmeter = Agilent34401A(
                opening.serial(port, baudrate, f"34401A {axis}"),
                name=f"34401A {axis}",
                timeout=timeout_s,
                line_frequency_hz=line_frequency_hz,
            )
        try:
            voltmeter.configure_dcv(range_v, nplc=nplc)
        except ValueError as exc:  # range_v or nplc the meter does not have
            raise ValueError(f"station descriptor: {where}: {exc}") from exc
        return ShuntAmmeter(voltmeter, shunt_ohm, u_shunt_ohm, name=f"ammeter {axis}")

    return open_


def _fluxgate(section: Mapping[str, Any]) -> Callable[[_Opening], Fluxgate]:
    where = "fluxgate"
    _check_driver(section, ("fluxgate",), where)
    port = _require(section, "port", where)
    baudrate = _integer(section, "baudrate", where, 9600, range(1, 10_000_001))
    rate_hz = _number(section, "rate_hz", where, 10.0)

    def open_(opening: _Opening) -> Fluxgate:
        return Fluxgate(opening.serial(port, baudrate, "fluxgate"), opening.clock,
                        rate_hz=rate_hz)

    return open_


def _serial_ports(data: Mapping[str, Any]) -> list[tuple[str, str, bool]]:
    """(port, user, shareable) for every serial port the descriptor names."""
    ports = [(data["magnetometer"]["port"], "magnetometer", False)]
    for axis, section in data["current_sources"].items():
        port = section.get("port") if section["driver"] == "scpi" else section.get("serial_port")
        if port is not None:
            ports.append((port, f"current source {axis}", False))
    for axis, section in (data.get("ammeters") or {}).items():
        meter = section["voltmeter"]
        ports.append((meter["port"], f"ammeter {axis}", meter["driver"] == "3458a"))
    if data.get("fluxgate") is not None:
        ports.append((data["fluxgate"]["port"], "fluxgate", False))
    return ports


def _check_ports(data: Mapping[str, Any]) -> None:
    """One instrument per serial port, except 3458As sharing a Prologix controller."""
    users: dict[str, list[tuple[str, bool]]] = {}
    for port, user, shareable in _serial_ports(data):
        users.setdefault(port, []).append((user, shareable))
    for port, named in users.items():
        if len(named) > 1 and not all(shareable for _, shareable in named):
            who = " and ".join(user for user, _ in named)
            raise ValueError(f"station descriptor: port {port!r} is used by both {who}")
    addresses: dict[tuple[str, int], str] = {}
    for axis, section in (data.get("ammeters") or {}).items():
        meter = section["voltmeter"]
        if meter["driver"] != "3458a":
            continue
        key = (meter["port"], meter["gpib_address"])
        if key in addresses:
            raise ValueError(
                f"station descriptor: {addresses[key]} and ammeter {axis} are both at"
                f" GPIB address {key[1]} on {key[0]!r}"
            )
        addresses[key] = f"ammeter {axis}"


def _prologix_timeouts_ms(ammeters: Mapping[str, Any]) -> dict[str, int]:
    """Per Prologix port, its ``++read_tmo_ms``: longer than the slowest 3458A reading on it.

    A reading takes 2·NPLC/line frequency (autozero on); the controller waits
    at most 3000 ms for the first byte.
    """
    timeouts: dict[str, int] = {}
    low, high = READ_TIMEOUT_MS
    for axis, section in ammeters.items():
        meter = section["voltmeter"]
        if meter["driver"] != "3458a":
            continue
        reading_ms = 2000 * meter.get("nplc", 10.0) / meter.get("line_frequency_hz", 50.0)
        needed = max(1000, math.ceil(reading_ms) + 500)
        if needed > high:
            raise ValueError(
                f"station descriptor: ammeter {axis} voltmeter: a reading takes"
                f" {reading_ms / 1000:g} s, longer than a Prologix controller waits"
                f" ({(high - 500) / 1000:g} s at most with margin): lower 'nplc'"
            )
        timeouts[meter["port"]] = max(timeouts.get(meter["port"], low), needed)
    return timeouts


def _close_quietly(thing: _Closable) -> None:
    try:
        thing.close()
    except Exception as exc:  # noqa: BLE001 - closing must not mask the original fault
        log.warning("closing %s failed: %s", getattr(thing, "name", thing), exc)


@dataclass
class Station:
    """The instruments of one lab PC.

    Leaving the ``with`` block puts every source in its safe state (0 A,
    output off), then stops the Modbus heartbeats and closes every port,
    whatever happened inside; it never raises.
    """

    name: str
    clock: Clock
    magnetometer: GSM19
    current_sources: dict[str, CurrentSource] = field(default_factory=dict)
    #: per axis, the current measured over a shunt (axes without one use the source's readback)
    ammeters: dict[str, ShuntAmmeter] = field(default_factory=dict)
    #: the magnetometer under test, if the station has one
    fluxgate: Fluxgate | None = None
    #: after leaving the ``with`` block: whether every source confirmed 0 A, output off
    safe_confirmed: bool | None = None

    @classmethod
    def from_descriptor(cls, descriptor: str | PathLike[str] | Mapping[str, Any]) -> Station:
        """Open the drivers named in a descriptor (a dict or a JSON file path).

        The whole descriptor is checked before any port is opened (``ValueError``
        naming the key); if an instrument then fails to open, the ports already
        opened are closed again and the :class:`InstrumentError` propagates.
        """
        if isinstance(descriptor, Mapping):
            data: Mapping[str, Any] = descriptor
        else:
            data = json.loads(Path(descriptor).read_text())
        clock = _clock_from(data.get("clock"))

        open_magnetometer = _magnetometer(
            _mapping(_require(data, "magnetometer", "station"), "magnetometer")
        )
        sources = _mapping(_require(data, "current_sources", "station"), "current_sources")
        open_sources: dict[str, Callable[[_Opening], CurrentSource]] = {}
        for axis, section in sources.items():
            if axis not in AXES:
                raise ValueError(f"station descriptor: unknown coil axis {axis!r} (use {AXES})")
            where = f"current source {axis}"
            open_sources[axis] = _current_source(axis, _mapping(section, where))
        ammeters = {} if data.get("ammeters") is None else _mapping(data["ammeters"], "ammeters")
        open_ammeters: dict[str, Callable[[_Opening], ShuntAmmeter]] = {}
        for axis, section in ammeters.items():
            if axis not in sources:
                raise ValueError(
                    f"station descriptor: ammeter {axis!r} has no current source on that axis"
                    f" (current sources: {sorted(sources)})"
                )
            max_current_a = float(sources[axis]["max_current_a"])
            open_ammeters[axis] = _ammeter(
                axis, _mapping(section, f"ammeter {axis}"), max_current_a
            )
        open_fluxgate = None
        if data.get("fluxgate") is not None:
            open_fluxgate = _fluxgate(_mapping(data["fluxgate"], "fluxgate"))
        _check_ports(data)

        opening = _Opening(clock, _prologix_timeouts_ms(ammeters))
        try:
            magnetometer = open_magnetometer(opening)
            drivers = {axis: open_(opening) for axis, open_ in open_sources.items()}
            shunts = {axis: open_(opening) for axis, open_ in open_ammeters.items()}
            fluxgate = open_fluxgate(opening) if open_fluxgate is not None else None
        except BaseException:
            opening.close_all()
            raise
        return cls(str(data.get("name", "station")), clock, magnetometer, drivers, shunts, fluxgate)

    def measure_current_a(self, axis: str) -> float:
        """Measure the current in coil ``axis`` in A: over its shunt when the axis has an
        ammeter, else the source's own readback."""
        if axis in self.ammeters:
            return self.ammeters[axis].read_current_a()
        if axis not in self.current_sources:
            raise ValueError(
                f"station {self.name!r}: no current source on axis {axis!r}"
                f" (has {sorted(self.current_sources)})"
            )
        return self.current_sources[axis].current_a

    def safe_state(self) -> bool:
        """Set every source to 0 A with output off; never raises. True if all confirmed."""
        results = []
        for axis, source in self.current_sources.items():
            try:
                results.append(source.safe_state())
            except Exception:  # the drivers' own never raise; be sure
                log.exception("station %s: safe state of current source %s failed", self.name, axis)
                results.append(False)
        return all(results)

    def close(self) -> None:
        """Close every driver, the sources first (Modbus: heartbeat, then link); never raises.

        A Modbus source's watchdog stays armed: closed with its output on, it trips.
        """
        devices: list[_Closable | None] = [
            *self.current_sources.values(),
            *self.ammeters.values(),
            self.fluxgate,
            self.magnetometer,
        ]
        for device in devices:
            if device is not None:
                _close_quietly(device)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            self.safe_confirmed = self.safe_state()
            if not self.safe_confirmed:
                log.error("station %s: safe state not confirmed for every source", self.name)
        finally:
            self.close()
