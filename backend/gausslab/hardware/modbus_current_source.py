"""Driver for a programmable bipolar current source on Modbus (TCP, or RTU on serial).

Register map (one device, the same over TCP and RTU; addresses 0-based as on the wire)
-------------------------------------------------------------------------------------
==================  ==========  =========  ==============================================
table, function     address     type       meaning
==================  ==========  =========  ==============================================
holding, FC03/FC16  0x0000-01   float32    current setpoint in A (write both words at once
                                           with FC16; a half write gets exception 02)
holding, FC03/FC06  0x0002      uint16     communication watchdog timeout in ms (0 = off)
coil, FC01/FC05     0x0000      bit        output enable (1 = on)
input, FC04         0x0000-01   float32    measured output current in A
input, FC04         0x0002      uint16     status word, see :class:`SourceStatus`
discrete, FC02      0x0000-02   bit        the status bits 0-2 again (for PLC-style polls)
==================  ==========  =========  ==============================================

**float32 word order**: IEEE 754 single, big-endian bytes *and* big-endian word
order ("ABCD", high word at the lower address): 0.95 A = ``0x3F73 0x3333``, so
the register at 0x0000 holds ``0x3F73`` and 0x0001 holds ``0x3333``. The
setpoint is therefore stored to float32 precision (0.95 reads back as
0.949999988...).

**Status word** (input register 0x0002): bit 0 output on, bit 1 watchdog
tripped (latched until the output is switched on again), bit 2 compliance (the
source cannot drive the setpoint into the load: over-current/over-voltage).

**Watchdog**: while the timeout is non-zero and the output is on, the device
drops its output to 0 A (setpoint 0, output off) and latches the tripped bit if
no request at all arrives for the timeout. The driver arms it and writes the
watchdog register again every ``heartbeat_period_s`` from a daemon thread, so
the coil is de-energised when the station process dies (the thread dies with
it), loses the link, or is closed with the output left on, yet not while the
station is alive.

**Exception responses** become :class:`InstrumentRejected` whose ``code`` is
the Modbus exception code and ``description`` its name (table
:data:`EXCEPTION_NAMES`): 02 ILLEGAL DATA ADDRESS (outside the map, half of
the setpoint), 03 ILLEGAL DATA VALUE (setpoint beyond the device's compliance,
not finite), 06 SLAVE DEVICE BUSY. No answer within the client's timeout is an
:class:`InstrumentTimeout`, a dropped connection an :class:`InstrumentError`.

Example frame (Modbus TCP, device id 1): setting 0.95 A sends ::

    00 01 00 00 00 0B 01 10 00 00 00 02 04 3F 73 33 33
    (transaction, protocol 0, length 11, unit 1, FC16 at 0x0000, 2 registers, 4 bytes)

and the device answers ``00 01 00 00 00 06 01 10 00 00 00 02``.

The driver enforces the **software current limit** ``max_current_a`` before
anything is sent, like :class:`~gausslab.hardware.current_source.ScpiCurrentSource`,
and offers the same surface (``current_setpoint_a``, ``output_enabled``,
``current_a``, ``safe_state()``, ``close()``).
"""

from __future__ import annotations

import enum
import logging
import math
import struct
import threading
import weakref
from collections.abc import Callable
from typing import Any, TypeVar

from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.client.base import ModbusBaseSyncClient
from pymodbus.exceptions import ConnectionException, ModbusException, ModbusIOException
from pymodbus.framer import FramerType

from gausslab.hardware.current_source import safe_state
from gausslab.hardware.errors import (
    InstrumentError,
    InstrumentRejected,
    InstrumentTimeout,
    MalformedResponse,
)

log = logging.getLogger(__name__)

#: holding registers
SETPOINT_REGISTER = 0x0000  #: float32, 2 registers
WATCHDOG_REGISTER = 0x0002  #: uint16 ms
#: coils
OUTPUT_COIL = 0x0000
#: input registers
MEASURED_REGISTER = 0x0000  #: float32, 2 registers
STATUS_REGISTER = 0x0002  #: uint16

#: Modbus exception codes and their names (Modbus Application Protocol v1.1b3, §7)
EXCEPTION_NAMES: dict[int, str] = {
    0x01: "ILLEGAL FUNCTION",
    0x02: "ILLEGAL DATA ADDRESS",
    0x03: "ILLEGAL DATA VALUE",
    0x04: "SLAVE DEVICE FAILURE",
    0x05: "ACKNOWLEDGE",
    0x06: "SLAVE DEVICE BUSY",
    0x07: "NEGATIVE ACKNOWLEDGE",
    0x08: "MEMORY PARITY ERROR",
    0x0A: "GATEWAY PATH UNAVAILABLE",
    0x0B: "GATEWAY TARGET DEVICE FAILED TO RESPOND",
}

_T = TypeVar("_T")


class SourceStatus(enum.IntFlag):
    """Bits of the status word (input register 0x0002)."""

    OUTPUT_ON = 0x0001
    WATCHDOG_TRIPPED = 0x0002
    COMPLIANCE = 0x0004


def float32_to_registers(value: float) -> list[int]:
    """Two registers holding ``value`` as float32, high word first (0.95 -> [0x3F73, 0x3333])."""
    high, low = struct.unpack(">HH", struct.pack(">f", value))
    return [high, low]


def registers_to_float32(registers: list[int]) -> float:
    """The float32 in two registers, high word first."""
    return struct.unpack(">f", struct.pack(">HH", *registers))[0]


def modbus_client(
    *,
    host: str | None = None,
    port: int = 502,
    serial_port: str | None = None,
    baudrate: int = 19200,
    parity: str = "E",
    stopbits: int = 1,
    timeout_s: float = 1.0,
    retries: int = 0,
    trace_packet: Callable[[bool, bytes], bytes] | None = None,
) -> ModbusBaseSyncClient:
    """A pymodbus sync client: Modbus TCP to ``host:port``, or RTU on ``serial_port``.

    Give exactly one of ``host`` and ``serial_port``. ``baudrate``, ``parity``
    ("E", "O", "N"; Modbus RTU defaults to 19200 8E1) and ``stopbits`` apply to
    RTU only. ``timeout_s`` is wall seconds per answer, ``retries`` the number
    of times a request without answer is repeated (0: fail at once).
    ``trace_packet(sending, frame)`` sees every frame (tests record the bytes).
    The client is not connected yet; :class:`ModbusCurrentSource` connects it.
    """
    if (host is None) == (serial_port is None):
        raise ValueError("give exactly one of host (Modbus TCP) and serial_port (Modbus RTU)")
    if host is not None:
        return ModbusTcpClient(
            host, port=port, timeout=timeout_s, retries=retries, trace_packet=trace_packet
        )
    return ModbusSerialClient(
        serial_port,
        framer=FramerType.RTU,
        baudrate=baudrate,
        parity=parity,
        stopbits=stopbits,
        timeout=timeout_s,
        retries=retries,
        trace_packet=trace_packet,
    )


def _within_limit(name: str, current_a: float, max_current_a: float) -> float:
    current_a = float(current_a)
    if not math.isfinite(current_a) or abs(current_a) > max_current_a:
        raise ValueError(
            f"{name}: {current_a!r} A refused, beyond the software current limit"
            f" of ±{max_current_a:g} A (max_current_a)"
        )
    return current_a


class ModbusCurrentSource:
    """A bipolar DC current source driving one coil axis, over Modbus.

    Parameters
    ----------
    client : a pymodbus sync client (see :func:`modbus_client`); connected here,
        closed by :meth:`close` (and here, if setting up the device fails).
    max_current_a : software limit in A; larger setpoints raise ``ValueError``
        and send nothing.
    device_id : Modbus unit/slave id of the source.
    name : e.g. ``"current source X"`` (used in messages).
    watchdog_s : device watchdog timeout in wall seconds (1 ms resolution, at
        most 65.535 s), written on opening and kept alive by a heartbeat thread;
        0 switches the watchdog off, None leaves the device's setting alone
        (and starts no heartbeat).
    heartbeat_period_s : wall seconds between keep-alive writes (default a
        quarter of ``watchdog_s``).
    """

    def __init__(
        self,
        client: ModbusBaseSyncClient,
        *,
        max_current_a: float,
        device_id: int = 1,
        name: str = "current source",
        watchdog_s: float | None = 2.0,
        heartbeat_period_s: float | None = None,
    ) -> None:
        if not max_current_a > 0:
            raise ValueError(f"max_current_a must be > 0 A, got {max_current_a!r}")
        watchdog_ms = None if watchdog_s is None else round(watchdog_s * 1000)
        if watchdog_ms is not None and not 0 <= watchdog_ms <= 0xFFFF:
            raise ValueError(f"watchdog_s must be within 0-65.535 s, got {watchdog_s!r}")
        if heartbeat_period_s is not None and not heartbeat_period_s > 0:
            raise ValueError(f"heartbeat_period_s must be > 0 s, got {heartbeat_period_s!r}")
        self.client = client
        self.max_current_a = float(max_current_a)
        self.device_id = device_id
        self.name = name
        self._watchdog_ms = watchdog_ms
        # The heartbeat thread and the acquisition share the client.
        self._lock = threading.RLock()
        self._heartbeat_stop: threading.Event | None = None
        self._heartbeat_thread: threading.Thread | None = None
        #: the last heartbeat failure (None while the heartbeat works)
        self.heartbeat_error: InstrumentError | None = None
        try:
            if not client.connect():
                raise InstrumentError(f"{name}: cannot connect to {client}")
            if watchdog_ms is not None:
                self.watchdog_s = watchdog_ms / 1000
                if watchdog_ms > 0:
                    self.start_heartbeat(heartbeat_period_s or watchdog_ms / 4000)
        except BaseException:
            self.close()
            raise

    # -- exchanges --------------------------------------------------------------
    @property
    def timeout(self) -> float:
        """Wall seconds to wait for each answer (the client's timeout)."""
        return float(self.client.comm_params.timeout_connect)

    @timeout.setter
    def timeout(self, seconds: float) -> None:
        self.client.comm_params.timeout_connect = float(seconds)

    def _call(self, what: str, request: Callable[[], _T]) -> _T:
        """Run one client request; map pymodbus outcomes onto the instrument errors."""
        with self._lock:
            try:
                response: Any = request()
            except ConnectionException as exc:
                raise InstrumentError(
                    f"{self.name}: {what} failed, connection lost: {exc}"
                ) from exc
            except ModbusIOException as exc:
                raise InstrumentTimeout(
                    f"{self.name}: no answer to {what} within {self.timeout:g} s ({exc})"
                ) from exc
            except ModbusException as exc:
                raise InstrumentError(f"{self.name}: {what} failed: {exc}") from exc
            except OSError as exc:
                raise InstrumentError(f"{self.name}: {what} failed: {exc}") from exc
        if response.isError():
            code = int(getattr(response, "exception_code", 0))
            description = EXCEPTION_NAMES.get(code, "UNKNOWN EXCEPTION")
            raise InstrumentRejected(
                f"{self.name} rejected {what}: Modbus exception {code:02X} {description}",
                code,
                description,
            )
        return response

    def _read_registers(self, kind: str, address: int, count: int) -> list[int]:
        if kind == "holding":
            read = self.client.read_holding_registers
        else:
            read = self.client.read_input_registers
        what = f"reading {count} {kind} register(s) at 0x{address:04X}"
        response = self._call(what, lambda: read(address, count=count, device_id=self.device_id))
        registers = list(getattr(response, "registers", []))
        if len(registers) != count:
            raise MalformedResponse(
                f"{self.name}: {count} registers expected from {what}, got {registers!r}",
                repr(registers).encode("ascii"),
            )
        return registers

    def _write_registers(self, what: str, address: int, values: list[int]) -> None:
        self._call(
            what, lambda: self.client.write_registers(address, values, device_id=self.device_id)
        )

    # -- controls and measurements --------------------------------------------------
    @property
    def current_setpoint_a(self) -> float:
        """Control the current setpoint in A (within ±max_current_a; float32 on the device)."""
        return registers_to_float32(self._read_registers("holding", SETPOINT_REGISTER, 2))

    @current_setpoint_a.setter
    def current_setpoint_a(self, current_a: float) -> None:
        current_a = _within_limit(self.name, current_a, self.max_current_a)
        self._write_registers(
            f"setpoint {current_a:g} A", SETPOINT_REGISTER, float32_to_registers(current_a)
        )

    @property
    def output_enabled(self) -> bool:
        """Control whether the output is on (bool, coil 0x0000)."""
        response = self._call(
            "reading the output coil",
            lambda: self.client.read_coils(OUTPUT_COIL, count=1, device_id=self.device_id),
        )
        bits = list(getattr(response, "bits", []))
        if not bits:
            raise MalformedResponse(f"{self.name}: no coil in {response}", b"")
        return bool(bits[0])

    @output_enabled.setter
    def output_enabled(self, on: bool) -> None:
        self._call(
            f"output {'on' if on else 'off'}",
            lambda: self.client.write_coil(OUTPUT_COIL, bool(on), device_id=self.device_id),
        )

    @property
    def current_a(self) -> float:
        """Measure the output current in A."""
        return registers_to_float32(self._read_registers("input", MEASURED_REGISTER, 2))

    @property
    def status(self) -> SourceStatus:
        """Read the status word: output on, watchdog tripped, compliance."""
        return SourceStatus(self._read_registers("input", STATUS_REGISTER, 1)[0] & 0x0007)

    @property
    def watchdog_s(self) -> float:
        """Control the device watchdog timeout in wall seconds (0 = off, 1 ms steps)."""
        return self._read_registers("holding", WATCHDOG_REGISTER, 1)[0] / 1000

    @watchdog_s.setter
    def watchdog_s(self, seconds: float) -> None:
        milliseconds = round(float(seconds) * 1000)
        if not 0 <= milliseconds <= 0xFFFF:
            raise ValueError(f"{self.name}: watchdog {seconds!r} s outside 0-65.535 s")
        self._call(
            f"watchdog {milliseconds} ms",
            lambda: self.client.write_register(
                WATCHDOG_REGISTER, milliseconds, device_id=self.device_id
            ),
        )
        self._watchdog_ms = milliseconds

    # -- keep-alive -------------------------------------------------------------
    def heartbeat(self) -> None:
        """Keep the device watchdog from tripping: rewrite the watchdog register once.

        Raises the instrument errors like any other request.
        """
        milliseconds = self._watchdog_ms
        if milliseconds is None:
            # The device's own setting: read it, which is a request too.
            self._read_registers("holding", WATCHDOG_REGISTER, 1)
            return
        self._call(
            "heartbeat",
            lambda: self.client.write_register(
                WATCHDOG_REGISTER, milliseconds, device_id=self.device_id
            ),
        )

    @property
    def heartbeat_running(self) -> bool:
        """Whether the keep-alive thread runs."""
        return self._heartbeat_thread is not None and self._heartbeat_thread.is_alive()

    def start_heartbeat(self, period_s: float) -> None:
        """Call :meth:`heartbeat` every ``period_s`` wall seconds from a daemon thread.

        The thread dies with the process (daemon) and ends by itself once this
        driver is garbage-collected, so it never outlives the station it
        vouches for. A failed heartbeat is logged and kept in
        :attr:`heartbeat_error`; the thread keeps trying.
        """
        if not period_s > 0:
            raise ValueError(f"heartbeat period must be > 0 s, got {period_s!r}")
        self.stop_heartbeat()
        stop = threading.Event()
        thread = threading.Thread(
            target=_heartbeat_loop,
            args=(weakref.ref(self), stop, float(period_s)),
            name=f"{self.name} heartbeat",
            daemon=True,
        )
        self._heartbeat_stop, self._heartbeat_thread = stop, thread
        thread.start()

    def stop_heartbeat(self) -> None:
        """Stop the keep-alive thread (the device watchdog then runs out)."""
        if self._heartbeat_stop is not None:
            self._heartbeat_stop.set()
        if self._heartbeat_thread is not None and self._heartbeat_thread is not (
            threading.current_thread()
        ):
            self._heartbeat_thread.join(timeout=5)
        self._heartbeat_stop = self._heartbeat_thread = None

    # -- life cycle -------------------------------------------------------------
    def safe_state(self) -> bool:
        """Set 0 A, then switch the output off; never raises (acknowledged writes: True)."""
        return safe_state(self)

    def close(self) -> None:
        """Stop the heartbeat and close the connection; never raises.

        The device watchdog stays armed: if the output was left on, it trips.
        """
        try:
            self.stop_heartbeat()
        except Exception as exc:  # noqa: BLE001 - closing must not mask the original fault
            log.debug("%s: stopping the heartbeat failed: %s", self.name, exc)
        try:
            with self._lock:
                self.client.close()
        except Exception as exc:  # noqa: BLE001
            log.debug("%s: closing the client failed: %s", self.name, exc)


def _heartbeat_loop(
    source_ref: weakref.ref[ModbusCurrentSource], stop: threading.Event, period_s: float
) -> None:
    """Body of the heartbeat thread; holds the driver only weakly between beats."""
    while not stop.wait(period_s):
        source = source_ref()
        if source is None:
            return
        try:
            source.heartbeat()
        except InstrumentError as exc:
            if source.heartbeat_error is None:
                log.warning("%s: heartbeat failed: %s", source.name, exc)
            source.heartbeat_error = exc
        else:
            source.heartbeat_error = None
        del source
