"""Modbus current-source driver: exact frames against the emulator (TCP) and a pty (RTU)."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import threading
import time
import tty
from datetime import UTC, datetime

import pytest
from pymodbus.client import ModbusSerialClient, ModbusTcpClient

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.errors import InstrumentError, InstrumentRejected, InstrumentTimeout
from gausslab.hardware.modbus_current_source import (
    ModbusCurrentSource,
    SourceStatus,
    float32_to_registers,
    modbus_client,
    registers_to_float32,
)
from gausslab.sim.modbus_source import ModbusCurrentSourceEmulator
from gausslab.sim.world import World

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)


@pytest.fixture
def world() -> World:
    return World(seed=3, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)


@pytest.fixture
def emulator(world):
    clock = AcceleratedClock(time.time(), EPOCH_SIM, 200.0)
    emulator = ModbusCurrentSourceEmulator(world, clock, "X", compliance_a=2.2)
    emulator.start()
    yield emulator
    emulator.stop()


class Frames:
    """Client-side record of every Modbus frame: ``sent`` requests, ``received`` answers."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.received: list[bytes] = []

    def __call__(self, sending: bool, data: bytes) -> bytes:
        (self.sent if sending else self.received).append(bytes(data))
        return data


@pytest.fixture
def frames() -> Frames:
    return Frames()


def open_source(emulator, frames=None, **kwargs) -> ModbusCurrentSource:
    client = modbus_client(
        host=emulator.host, port=emulator.port, timeout_s=0.3, trace_packet=frames
    )
    kwargs.setdefault("watchdog_s", None)
    return ModbusCurrentSource(client, max_current_a=2.0, name="current source X", **kwargs)


@pytest.fixture
def source(emulator, frames):
    source = open_source(emulator, frames)
    yield source
    source.close()


def test_float32_word_order_is_high_word_first():
    assert float32_to_registers(0.95) == [0x3F73, 0x3333]
    assert float32_to_registers(-2.0) == [0xC000, 0x0000]
    assert registers_to_float32([0x3F73, 0x3333]) == pytest.approx(0.95, abs=1e-7)


def test_exact_tcp_frames_of_writes_and_reads(source, frames):
    source.output_enabled = True
    source.current_setpoint_a = 0.95
    assert source.current_setpoint_a == pytest.approx(0.95, abs=1e-7)
    assert source.output_enabled is True
    source.current_a  # noqa: B018
    assert source.status == SourceStatus.OUTPUT_ON
    assert frames.sent == [
        bytes.fromhex("0001 0000 0006 01 05 0000 FF00"),  # FC05 coil 0 on
        bytes.fromhex("0002 0000 000B 01 10 0000 0002 04 3F73 3333"),  # FC16 setpoint 0.95 A
        bytes.fromhex("0003 0000 0006 01 03 0000 0002"),  # FC03 setpoint
        bytes.fromhex("0004 0000 0006 01 01 0000 0001"),  # FC01 output coil
        bytes.fromhex("0005 0000 0006 01 04 0000 0002"),  # FC04 measured current
        bytes.fromhex("0006 0000 0006 01 04 0002 0001"),  # FC04 status word
    ]
    assert frames.received[:4] == [
        bytes.fromhex("0001 0000 0006 01 05 0000 FF00"),
        bytes.fromhex("0002 0000 0006 01 10 0000 0002"),
        bytes.fromhex("0003 0000 0007 01 03 04 3F73 3333"),
        bytes.fromhex("0004 0000 0004 01 01 01 01"),
    ]
    assert frames.received[5] == bytes.fromhex("0006 0000 0005 01 04 02 0001")


def test_register_values_written_reach_the_device_and_the_coil(emulator, world, source):
    source.output_enabled = True
    source.current_setpoint_a = -0.95
    assert list(emulator.writes) == [(5, 0, [True]), (16, 0, [0xBF73, 0x3333])]
    assert emulator.setpoint_a == registers_to_float32([0xBF73, 0x3333])
    actual = world.current_a("X")
    assert actual == pytest.approx(-0.95 * (1 + emulator.gain_error) + emulator.offset_a, abs=1e-7)
    # The ammeter shows the true current (gain and offset error included), as float32.
    assert source.current_a == pytest.approx(actual, abs=5e-6)
    source.output_enabled = False
    assert world.current_a("X") == 0.0
    assert source.status == SourceStatus(0)


def test_software_limit_refusal_sends_nothing(emulator, source, frames):
    with pytest.raises(ValueError, match=r"software current limit of ±2 A"):
        source.current_setpoint_a = 2.1
    with pytest.raises(ValueError, match="software current limit"):
        source.current_setpoint_a = float("nan")
    assert frames.sent == []
    assert list(emulator.requests) == []


def test_setpoint_beyond_compliance_is_rejected_naming_the_exception(emulator, world, source):
    source.max_current_a = 5.0  # a wrongly configured software limit
    with pytest.raises(InstrumentRejected, match=r"exception 03 ILLEGAL DATA VALUE") as info:
        source.current_setpoint_a = 3.0
    assert (info.value.code, info.value.description) == (3, "ILLEGAL DATA VALUE")
    assert emulator.setpoint_a == 0.0
    assert world.current_a("X") == 0.0


@pytest.mark.parametrize(("code", "name"), [(6, "SLAVE DEVICE BUSY"), (4, "SLAVE DEVICE FAILURE")])
def test_exception_fault_is_rejected_naming_the_code(emulator, source, code, name):
    emulator.exception_code = code
    emulator.fault = "exception"
    with pytest.raises(InstrumentRejected, match=f"exception {code:02X} {name}") as info:
        source.current_a  # noqa: B018
    assert (info.value.code, info.value.description) == (code, name)
    with pytest.raises(InstrumentRejected, match=name):
        source.output_enabled = True
    assert emulator.output_on is False  # not executed
    emulator.fault = None
    source.output_enabled = True
    assert emulator.output_on is True


def test_silent_device_is_a_timeout(emulator, source):
    emulator.fault = "no_response"
    started = time.monotonic()
    with pytest.raises(InstrumentTimeout, match=r"no answer to reading 2 input register"):
        source.current_a  # noqa: B018
    assert 0.25 < time.monotonic() - started < 1.5
    emulator.fault = None
    assert source.output_enabled is False


def test_dropped_connection_is_an_instrument_error_and_the_client_reconnects(emulator, source):
    source.output_enabled = True
    emulator.fault = "disconnect"
    time.sleep(0.05)
    with pytest.raises(InstrumentError, match="connection lost") as info:
        source.current_a  # noqa: B018
    assert not isinstance(info.value, InstrumentRejected | InstrumentTimeout)
    emulator.fault = None
    assert source.output_enabled is True  # a new connection, same device


def test_safe_state_never_raises_and_zeroes_before_switching_off(emulator, world, source):
    source.output_enabled = True
    source.current_setpoint_a = 1.5
    emulator.fault = "no_response"
    assert source.safe_state() is False
    assert world.current_a("X") != 0.0  # the dead device did not hear it
    emulator.fault = None
    emulator.writes.clear()
    assert source.safe_state() is True
    assert list(emulator.writes) == [(16, 0, [0, 0]), (5, 0, [False])]
    assert world.current_a("X") == 0.0


def test_opening_arms_the_watchdog_and_the_heartbeat_keeps_it_from_tripping(emulator, world):
    source = open_source(emulator, watchdog_s=0.2, heartbeat_period_s=0.05)
    try:
        assert emulator.watchdog_ms == 200
        assert source.watchdog_s == 0.2
        source.output_enabled = True
        source.current_setpoint_a = 1.0
        time.sleep(0.6)  # three timeouts without a request from the acquisition
        assert (emulator.trips, emulator.output_on) == (0, True)
        heartbeats = [r for r in emulator.requests if r == (6, 2)]
        assert len(heartbeats) >= 5
        assert source.heartbeat_running and source.heartbeat_error is None

        source.stop_heartbeat()
        assert source.status == SourceStatus.OUTPUT_ON  # the last request
        stopped = time.monotonic()
        while emulator.output_on and time.monotonic() - stopped < 2:
            time.sleep(0.005)
        assert 0.19 <= time.monotonic() - stopped < 0.45
        assert world.current_a("X") == 0.0
        assert source.status == SourceStatus.WATCHDOG_TRIPPED
        assert (source.output_enabled, source.current_setpoint_a) == (False, 0.0)
        source.output_enabled = True  # clears the latched trip
        assert source.status == SourceStatus.OUTPUT_ON
    finally:
        source.close()


def test_heartbeat_failure_is_kept_and_the_thread_goes_on(emulator):
    source = open_source(emulator, watchdog_s=0.2, heartbeat_period_s=0.02)
    try:
        emulator.fault = "exception"
        time.sleep(0.1)
        assert isinstance(source.heartbeat_error, InstrumentRejected)
        emulator.fault = None
        time.sleep(0.1)
        assert source.heartbeat_error is None
        assert source.heartbeat_running
    finally:
        source.close()
    assert not source.heartbeat_running


def test_the_watchdog_trips_when_the_station_process_dies(emulator, world):
    station = (
        "import sys, time\n"
        "from gausslab.hardware.modbus_current_source import ModbusCurrentSource, modbus_client\n"
        "client = modbus_client(host='127.0.0.1', port=int(sys.argv[1]))\n"
        "source = ModbusCurrentSource(client, max_current_a=2.0, watchdog_s=0.3)\n"
        "source.output_enabled = True\n"
        "source.current_setpoint_a = 0.5\n"
        "print('energised', flush=True)\n"
        "time.sleep(60)\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", station, str(emulator.port)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout.readline() == "energised\n"
        time.sleep(0.5)
        assert emulator.output_on and emulator.trips == 0  # the child's heartbeat
        child.kill()
        child.wait(timeout=5)
        killed = time.monotonic()
        while emulator.output_on and time.monotonic() - killed < 2:
            time.sleep(0.005)
        assert time.monotonic() - killed < 0.55
        assert emulator.watchdog_tripped and world.current_a("X") == 0.0
    finally:
        child.kill()
        child.stdout.close()


def test_unreachable_device_is_an_instrument_error(emulator):
    port = emulator.port
    emulator.stop()
    with pytest.raises(InstrumentError, match="cannot connect"):
        ModbusCurrentSource(
            modbus_client(host="127.0.0.1", port=port, timeout_s=0.2), max_current_a=2.0
        )


def test_client_factory_chooses_tcp_or_rtu():
    tcp = modbus_client(host="127.0.0.1", port=1502)
    rtu = modbus_client(serial_port="/dev/ttyUSB0", baudrate=9600)
    assert isinstance(tcp, ModbusTcpClient) and tcp.comm_params.port == 1502
    assert isinstance(rtu, ModbusSerialClient) and rtu.comm_params.baudrate == 9600
    assert (rtu.comm_params.parity, rtu.comm_params.stopbits) == ("E", 1)
    for wrong in ({}, {"host": "h", "serial_port": "/dev/ttyS0"}):
        with pytest.raises(ValueError, match="exactly one of host"):
            modbus_client(**wrong)


# -- Modbus RTU over a real pty ---------------------------------------------------------


def crc16(frame: bytes) -> bytes:
    """Modbus CRC-16 (poly 0xA001 reflected, init 0xFFFF), low byte first."""
    crc = 0xFFFF
    for byte in frame:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc.to_bytes(2, "little")


def rtu(hex_frame: str) -> bytes:
    frame = bytes.fromhex(hex_frame)
    return frame + crc16(frame)


class RtuPeer:
    """A scripted RTU slave on the master end of a pty: answers each expected frame."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.received = b""
        self._script: list[tuple[bytes, bytes | None]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def script(self, *exchanges: tuple[bytes, bytes | None]) -> None:
        self._script.extend(exchanges)

    def _run(self) -> None:
        pending = b""
        while not self._stop.is_set():
            if not select.select([self.master], [], [], 0.02)[0]:
                continue
            data = os.read(self.master, 256)
            self.received += data
            pending += data
            if self._script and pending == self._script[0][0]:
                _, reply = self._script.pop(0)
                pending = b""
                if reply is not None:
                    os.write(self.master, reply)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        os.close(self.master)
        os.close(self._slave)


def test_crc_of_a_textbook_frame():
    assert rtu("01 03 0000 0001") == bytes.fromhex("01 03 0000 0001 840A")


def test_exact_rtu_frames_on_a_serial_port():
    peer = RtuPeer()
    source = ModbusCurrentSource(
        modbus_client(serial_port=peer.port, parity="N", timeout_s=0.5),  # ptys lack parity
        max_current_a=2.0,
        device_id=0x11,
        watchdog_s=None,
    )
    try:
        peer.script(
            (rtu("11 10 0000 0002 04 3F00 0000"), rtu("11 10 0000 0002")),  # setpoint 0.5 A
            (rtu("11 04 0000 0002"), rtu("11 04 04 3F00 0831")),  # measured current
            (rtu("11 10 0000 0002 04 3FF3 3333"), rtu("11 90 03")),  # 1.9 A: ILLEGAL DATA VALUE
        )
        source.current_setpoint_a = 0.5
        assert source.current_a == registers_to_float32([0x3F00, 0x0831])
        with pytest.raises(InstrumentRejected, match="03 ILLEGAL DATA VALUE"):
            source.current_setpoint_a = 1.9
        assert peer.received == (
            rtu("11 10 0000 0002 04 3F00 0000")
            + rtu("11 04 0000 0002")
            + rtu("11 10 0000 0002 04 3FF3 3333")
        )
    finally:
        source.close()
        peer.close()
