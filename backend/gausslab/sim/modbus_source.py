"""An emulated bipolar current source speaking Modbus TCP on 127.0.0.1.

The register map is the one documented in
:mod:`gausslab.hardware.modbus_current_source` (setpoint float32 at holding
0x0000-01, watchdog ms at holding 0x0002, output coil 0x0000, measured current
float32 at input 0x0000-01, status word at input 0x0002; discrete inputs
0x0000-02 mirror the status bits). A pymodbus :class:`ModbusTcpServer` runs in
the emulator's own thread with its own asyncio loop, on a free port chosen at
:meth:`~ModbusCurrentSourceEmulator.start` (``host``, ``port``).

Device behaviour:

- a setpoint beyond ``compliance_a`` (or not finite) is refused with exception
  03 ILLEGAL DATA VALUE and changes nothing; writing only one word of it gives
  02 ILLEGAL DATA ADDRESS;
- the coil current is ``setpoint·(1 + gain_error) + offset_a`` while the output
  is on, 0 A when off, limited to ``compliance_v / load_ohm`` (status bit
  COMPLIANCE set while limited); every change goes to ``world.set_current`` at
  the simulated time of the request;
- **communication watchdog**: while the watchdog register is non-zero and the
  output is on, a gap of that many *wall* milliseconds without any request
  drops the output (setpoint 0 A, output off) and latches the WATCHDOG_TRIPPED
  bit until the output is switched on again.

Faults (``emulator.fault = ...``):

- ``"exception"``: every request is answered with the exception
  ``exception_code`` (default 06 SLAVE DEVICE BUSY) and executes nothing;
- ``"no_response"``: requests are neither executed nor answered (a pulled
  cable; they do not feed the watchdog either);
- ``"disconnect"``: every TCP connection is closed by the device as soon as it
  is made (the driver's requests fail with a lost connection).
"""

from __future__ import annotations

import asyncio
import logging
import math
import struct
import threading
import time
from collections import deque

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ModbusPDU
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.modbus_current_source import (
    MEASURED_REGISTER,
    OUTPUT_COIL,
    SETPOINT_REGISTER,
    STATUS_REGISTER,
    WATCHDOG_REGISTER,
    SourceStatus,
)
from gausslab.sim.emulators import Faultable
from gausslab.sim.world import World

log = logging.getLogger(__name__)

_POLL_S = 0.005  # watchdog and fault poll of the server loop, wall s
_COILS = (1, 5, 15)
_DISCRETE_INPUTS = (2,)
_HOLDING = (3, 6, 16, 22, 23)
_INPUT = (4,)


def _float32_registers(value: float) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def _registers_float32(high: int, low: int) -> float:
    return struct.unpack(">f", struct.pack(">HH", high, low))[0]


class ModbusCurrentSourceEmulator(Faultable):
    """Modbus TCP current source feeding coil ``axis`` of the world.

    Parameters
    ----------
    world : the physics model whose coil current this source sets.
    clock : stamps each current change with simulated time.
    axis : "X", "Y" or "Z".
    device_id : Modbus unit id the device answers to.
    host : interface to listen on.
    compliance_a : largest setpoint magnitude in A accepted (else ILLEGAL DATA VALUE).
    gain_error : relative error of the output current.
    offset_a : output offset in A.
    load_ohm, compliance_v : coil resistance in Ω and the source's voltage
        compliance in V; the current is limited to ``compliance_v / load_ohm``.
    exception_code : the answer of the ``"exception"`` fault (a Modbus
        exception code, default 06 SLAVE DEVICE BUSY).
    """

    faults = ("exception", "no_response", "disconnect")

    def __init__(
        self,
        world: World,
        clock: AcceleratedClock,
        axis: str,
        *,
        device_id: int = 1,
        host: str = "127.0.0.1",
        compliance_a: float = 2.2,
        gain_error: float = 30e-6,
        offset_a: float = 4e-6,
        load_ohm: float = 1.0,
        compliance_v: float = 10.0,
        exception_code: int = ExcCodes.DEVICE_BUSY,
    ) -> None:
        self.name = f"modbus current_source {axis}"
        self.world = world
        self.clock = clock
        self.axis = axis
        self.device_id = device_id
        self.host = host
        self.port: int | None = None  #: the TCP port, known once started
        self.compliance_a = compliance_a
        self.gain_error = gain_error
        self.offset_a = offset_a
        self.load_ohm = load_ohm
        self.compliance_v = compliance_v
        self.exception_code = exception_code
        # Device state (the registers are filled from it on every read).
        self.setpoint_a = 0.0
        self.output_on = False
        self.watchdog_ms = 0
        self.watchdog_tripped = False
        self.in_compliance = False
        self.trips = 0  #: how often the watchdog tripped
        #: (function code, address) of the last requests heard
        self.requests: deque[tuple[int, int | None]] = deque(maxlen=1000)
        #: (function code, address, values) of the last writes executed
        self.writes: deque[tuple[int, int, list[int] | list[bool]]] = deque(maxlen=1000)
        self._fault: str | None = None
        self._last_request = time.monotonic()
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run_logged, name=self.name, daemon=True)

    @property
    def exception_code(self) -> ExcCodes:
        """The Modbus exception code every request gets under the ``"exception"`` fault."""
        return self._exception_code

    @exception_code.setter
    def exception_code(self, code: int) -> None:
        self._exception_code = ExcCodes(code)  # ValueError for a code Modbus does not define

    @property
    def status(self) -> SourceStatus:
        """The status word the device reports now."""
        status = SourceStatus(0)
        if self.output_on:
            status |= SourceStatus.OUTPUT_ON
        if self.watchdog_tripped:
            status |= SourceStatus.WATCHDOG_TRIPPED
        if self.in_compliance:
            status |= SourceStatus.COMPLIANCE
        return status

    # -- life cycle -------------------------------------------------------------
    def start(self) -> None:
        """Start the server thread; returns once it listens on ``port``."""
        self._thread.start()
        if not self._ready.wait(timeout=10) or self.port is None:
            self.stop()
            raise RuntimeError(f"{self.name}: Modbus server did not start: {self._error!r}")

    def stop(self) -> None:
        """Close every connection and the listening socket, and end the thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)

    def _run_logged(self) -> None:
        try:
            asyncio.run(self._serve())
        except Exception as exc:
            self._error = exc
            log.exception("%s emulator crashed", self.name)
        finally:
            self._ready.set()

    async def _serve(self) -> None:
        # Separate tables (coils, discrete inputs, holding, input), 0-based.
        device = SimDevice(
            self.device_id,
            simdata=(
                [SimData(OUTPUT_COIL, values=False, datatype=DataType.BITS)],
                [SimData(0, values=[False] * 3, datatype=DataType.BITS)],
                [SimData(SETPOINT_REGISTER, count=3, values=0, datatype=DataType.REGISTERS)],
                [SimData(MEASURED_REGISTER, count=3, values=0, datatype=DataType.REGISTERS)],
            ),
            action=self._action,
        )
        server = ModbusTcpServer(device, address=(self.host, 0), trace_pdu=self._trace_pdu)
        await server.serve_forever(background=True)
        self.port = server.transport.sockets[0].getsockname()[1]
        self._ready.set()
        try:
            while not self._stop.is_set():
                if self._fault == "disconnect":
                    for connection in list(server.active_connections.values()):
                        connection.close()
                self._check_watchdog()
                await asyncio.sleep(_POLL_S)
        finally:
            await server.shutdown()

    # -- the device -------------------------------------------------------------
    def _trace_pdu(self, sending: bool, pdu: ModbusPDU) -> ModbusPDU | None:
        """Every request decoded: feeds the watchdog, or is dropped (None) by a fault."""
        if sending:
            return pdu
        if self._fault in ("no_response", "disconnect"):
            return None  # pymodbus then neither executes nor answers it
        with self._lock:
            self._last_request = time.monotonic()
            self.requests.append((pdu.function_code, getattr(pdu, "address", None)))
        return pdu

    async def _action(
        self,
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        registers: list[int],
        values: list[int] | list[bool] | None,
    ) -> ExcCodes | None:
        """pymodbus datastore hook: runs before every read and write of a table."""
        with self._lock:
            if self._fault == "exception":
                return self.exception_code
            if values is None:
                self._fill(function_code, start_address, registers)
                return None
            return self._write(function_code, address, values)

    def _fill(self, function_code: int, start_address: int, registers: list[int]) -> None:
        """Put the device state into the table being read (``registers`` from ``start_address``)."""

        def put(address: int, words: list[int]) -> None:
            offset = address - start_address
            registers[offset : offset + len(words)] = words

        if function_code in _COILS:
            put(OUTPUT_COIL // 16, [int(self.output_on)])
        elif function_code in _DISCRETE_INPUTS:
            put(0, [int(self.status)])
        elif function_code in _HOLDING:
            put(SETPOINT_REGISTER, _float32_registers(self.setpoint_a))
            put(WATCHDOG_REGISTER, [self.watchdog_ms])
        elif function_code in _INPUT:
            put(MEASURED_REGISTER, _float32_registers(self.world.sample_current_a(self.axis)))
            put(STATUS_REGISTER, [int(self.status)])

    def _write(
        self, function_code: int, address: int, values: list[int] | list[bool]
    ) -> ExcCodes | None:
        if function_code in _COILS:
            if address != OUTPUT_COIL:
                return ExcCodes.ILLEGAL_ADDRESS
            self.writes.append((function_code, address, list(values)))
            self.output_on = bool(values[0])
            if self.output_on:
                self.watchdog_tripped = False
            self._apply()
            return None
        # holding registers
        words = dict(zip(range(address, address + len(values)), (int(v) for v in values)))
        setpoint_words = (SETPOINT_REGISTER, SETPOINT_REGISTER + 1)
        touched = [a in words for a in setpoint_words]
        if any(touched) and not all(touched):
            return ExcCodes.ILLEGAL_ADDRESS  # half a float32
        setpoint = self.setpoint_a
        if all(touched):
            setpoint = _registers_float32(*(words[a] for a in setpoint_words))
            if not math.isfinite(setpoint) or abs(setpoint) > self.compliance_a:
                return ExcCodes.ILLEGAL_VALUE
        self.writes.append((function_code, address, list(values)))
        self.setpoint_a = setpoint
        self.watchdog_ms = words.get(WATCHDOG_REGISTER, self.watchdog_ms)
        self._apply()
        return None

    def _apply(self) -> None:
        """Drive the coil: the world sees the new current from the simulated time now on."""
        actual = self.setpoint_a * (1 + self.gain_error) + self.offset_a if self.output_on else 0.0
        limit = self.compliance_v / self.load_ohm
        self.in_compliance = abs(actual) > limit
        if self.in_compliance:
            actual = math.copysign(limit, actual)
        self.world.set_current(self.axis, actual, at=self.clock.now())

    def _check_watchdog(self) -> None:
        with self._lock:
            if not (self.watchdog_ms and self.output_on):
                return
            silent_s = time.monotonic() - self._last_request
            if silent_s <= self.watchdog_ms / 1000:
                return
            self.setpoint_a = 0.0
            self.output_on = False
            self.watchdog_tripped = True
            self.trips += 1
            self._apply()
        log.warning(
            "%s: watchdog tripped after %.3f s without a request: output dropped to 0 A",
            self.name,
            silent_s,
        )
