"""The emulated Modbus TCP current source: raw frames, watchdog, compliance and faults."""

from __future__ import annotations

import socket
import struct
import time
from datetime import UTC, datetime, timedelta

import pytest
from pymodbus.client import ModbusTcpClient

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.modbus_current_source import SourceStatus
from gausslab.sim.modbus_source import ModbusCurrentSourceEmulator
from gausslab.sim.world import World

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)


@pytest.fixture
def world() -> World:
    return World(seed=5, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)


@pytest.fixture
def clock() -> AcceleratedClock:
    return AcceleratedClock(time.time(), EPOCH_SIM, 200.0)


@pytest.fixture
def make_emulator(world, clock):
    made: list[ModbusCurrentSourceEmulator] = []

    def make(**kwargs) -> ModbusCurrentSourceEmulator:
        emulator = ModbusCurrentSourceEmulator(world, clock, kwargs.pop("axis", "Y"), **kwargs)
        emulator.start()
        made.append(emulator)
        return emulator

    yield make
    for emulator in made:
        emulator.stop()


@pytest.fixture
def emulator(make_emulator) -> ModbusCurrentSourceEmulator:
    return make_emulator()


@pytest.fixture
def raw(emulator):
    """A plain TCP socket to the emulator."""
    sock = socket.create_connection((emulator.host, emulator.port), timeout=1.0)
    yield sock
    sock.close()


@pytest.fixture
def client(emulator):
    client = ModbusTcpClient(emulator.host, port=emulator.port, timeout=0.3, retries=0)
    assert client.connect()
    yield client
    client.close()


def exchange(sock: socket.socket, request_hex: str) -> bytes:
    sock.sendall(bytes.fromhex(request_hex))
    header = sock.recv(7)
    (length,) = struct.unpack(">H", header[4:6])
    body = b""
    while len(body) < length - 1:
        body += sock.recv(length - 1 - len(body))
    return header + body


def test_listens_on_a_free_local_port(make_emulator, emulator):
    other = make_emulator(axis="Z")
    assert emulator.host == "127.0.0.1"
    assert emulator.port != other.port and emulator.port > 0


def test_raw_write_frames_set_the_coil_current(emulator, world, clock, raw):
    before = clock.now()
    # FC16: transaction 0x1234, unit 1, 2 registers at 0x0000, 4 bytes: float32 0.95 high word first
    answer = exchange(raw, "1234 0000 000B 01 10 0000 0002 04 3F73 3333")
    assert answer == bytes.fromhex("1234 0000 0006 01 10 0000 0002")
    assert emulator.setpoint_a == struct.unpack(">f", bytes.fromhex("3F733333"))[0]
    assert world.current_a("Y") == 0.0  # output still off
    # FC05 coil 0 on: echoed
    assert exchange(raw, "1235 0000 0006 01 05 0000 FF00") == bytes.fromhex(
        "1235 0000 0006 01 05 0000 FF00"
    )
    after = clock.now()
    expected = emulator.setpoint_a * (1 + emulator.gain_error) + emulator.offset_a
    assert world.current_a("Y") == pytest.approx(expected, rel=1e-12)
    # stamped with the simulated time of the request
    assert world.current_a("Y", before - timedelta(seconds=1)) == 0.0
    assert world.current_a("Y", after) == world.current_a("Y")
    assert list(emulator.writes) == [(16, 0, [0x3F73, 0x3333]), (5, 0, [True])]


def test_raw_read_frames_give_setpoint_watchdog_measurement_and_status(emulator, world, raw):
    exchange(raw, "0001 0000 000D 01 10 0000 0003 06 BF80 0000 01F4")  # -1 A, watchdog 500 ms
    exchange(raw, "0002 0000 0006 01 05 0000 FF00")
    assert exchange(raw, "0003 0000 0006 01 03 0000 0003") == bytes.fromhex(
        "0003 0000 0009 01 03 06 BF80 0000 01F4"
    )
    answer = exchange(raw, "0004 0000 0006 01 04 0000 0003")
    assert answer[:9] == bytes.fromhex("0004 0000 0009 01 04 06")
    measured, status = struct.unpack(">fH", answer[9:])
    assert measured == pytest.approx(world.current_a("Y"), abs=5e-6)
    assert status == SourceStatus.OUTPUT_ON
    assert exchange(raw, "0005 0000 0006 01 02 0000 0003") == bytes.fromhex(
        "0005 0000 0004 01 02 01 01"
    )
    assert exchange(raw, "0006 0000 0006 01 01 0000 0001") == bytes.fromhex(
        "0006 0000 0004 01 01 01 01"
    )


@pytest.mark.parametrize(
    ("request_hex", "code"),
    [
        ("0001 0000 000B 01 10 0000 0002 04 4040 0000", 0x03),  # 3 A, beyond 2.2 A compliance
        ("0001 0000 000B 01 10 0000 0002 04 7FC0 0000", 0x03),  # NaN
        ("0001 0000 0006 01 06 0001 0000", 0x02),  # the low word of the setpoint alone
        ("0001 0000 0006 01 03 0010 0001", 0x02),  # no register there
        ("0001 0000 0006 01 05 0003 FF00", 0x02),  # no coil there
    ],
)
def test_refused_requests_answer_an_exception_and_change_nothing(
    emulator, world, raw, request_hex, code
):
    function = bytes.fromhex(request_hex)[7]
    assert exchange(raw, request_hex) == bytes.fromhex("0001 0000 0003 01") + bytes(
        [function | 0x80, code]
    )
    assert (emulator.setpoint_a, emulator.output_on, list(emulator.writes)) == (0.0, False, [])
    assert world.current_a("Y") == 0.0


def wait_until_off(emulator, limit_s: float = 2.0) -> float:
    started = time.monotonic()
    while emulator.output_on and time.monotonic() - started < limit_s:
        time.sleep(0.002)
    return time.monotonic() - started


def test_watchdog_drops_the_output_within_its_timeout_of_silence(emulator, world, client):
    client.write_register(2, 200, device_id=1)
    client.write_registers(0, [0x3F80, 0x0000], device_id=1)  # 1 A
    client.write_coil(0, True, device_id=1)
    silent_s = wait_until_off(emulator)  # the client says nothing more
    assert 0.19 <= silent_s < 0.35
    assert (emulator.setpoint_a, emulator.watchdog_tripped, emulator.trips) == (0.0, True, 1)
    assert world.current_a("Y") == 0.0
    status = client.read_input_registers(2, count=1, device_id=1).registers[0]
    assert status == SourceStatus.WATCHDOG_TRIPPED  # latched ...
    assert client.read_coils(0, count=1, device_id=1).bits[0] is False
    client.write_registers(0, [0x3F80, 0x0000], device_id=1)
    assert client.read_input_registers(2, count=1, device_id=1).registers[0] == 2  # ... still
    client.write_coil(0, True, device_id=1)  # until the output is switched on again
    status = client.read_input_registers(2, count=1, device_id=1).registers[0]
    assert status == SourceStatus.OUTPUT_ON
    assert world.current_a("Y") == pytest.approx(1.0, abs=1e-4)


def test_any_request_feeds_the_watchdog_and_zero_switches_it_off(emulator, client):
    client.write_register(2, 150, device_id=1)
    client.write_coil(0, True, device_id=1)
    for _ in range(12):  # 0.6 s of reads 50 ms apart
        time.sleep(0.05)
        client.read_input_registers(0, count=3, device_id=1)
    assert emulator.output_on and emulator.trips == 0
    client.write_register(2, 0, device_id=1)
    time.sleep(0.3)
    assert emulator.output_on and emulator.trips == 0


def test_no_response_fault_neither_executes_nor_feeds_the_watchdog(emulator, world, client):
    client.write_register(2, 200, device_id=1)
    client.write_coil(0, True, device_id=1)
    emulator.fault = "no_response"
    with pytest.raises(Exception, match="No response"):
        client.write_registers(0, [0x3F80, 0x0000], device_id=1)
    assert emulator.setpoint_a == 0.0  # the pulled cable: the device never heard it
    assert wait_until_off(emulator) < 0.35  # and its watchdog ran out
    emulator.fault = None
    assert client.read_input_registers(2, count=1, device_id=1).registers[0] == 2


def test_exception_fault_answers_the_chosen_code_to_everything(make_emulator):
    emulator = make_emulator(exception_code=0x04)
    emulator.fault = "exception"
    with socket.create_connection((emulator.host, emulator.port), timeout=1.0) as sock:
        assert exchange(sock, "0007 0000 0006 01 04 0000 0002") == bytes.fromhex(
            "0007 0000 0003 01 84 04"
        )
        emulator.exception_code = 0x06  # SLAVE DEVICE BUSY
        assert exchange(sock, "0008 0000 0006 01 05 0000 FF00") == bytes.fromhex(
            "0008 0000 0003 01 85 06"
        )
    assert emulator.output_on is False
    with pytest.raises(ValueError):
        emulator.exception_code = 0x09  # not a Modbus exception code


def test_disconnect_fault_closes_every_connection_until_cleared(emulator, raw):
    emulator.fault = "disconnect"
    raw.settimeout(1.0)
    assert raw.recv(16) == b""  # the device closed the connection
    with socket.create_connection((emulator.host, emulator.port), timeout=1.0) as sock:
        assert sock.recv(16) == b""  # and every new one
    emulator.fault = None
    with socket.create_connection((emulator.host, emulator.port), timeout=1.0) as sock:
        assert exchange(sock, "0001 0000 0006 01 01 0000 0001") == bytes.fromhex(
            "0001 0000 0004 01 01 01 00"
        )


def test_voltage_compliance_limits_the_current_and_sets_the_status_bit(make_emulator, world):
    emulator = make_emulator(axis="X", load_ohm=8.0, compliance_v=10.0)  # at most 1.25 A
    with socket.create_connection((emulator.host, emulator.port), timeout=1.0) as sock:
        exchange(sock, "0001 0000 000B 01 10 0000 0002 04 3FC0 0000")  # 1.5 A
        exchange(sock, "0002 0000 0006 01 05 0000 FF00")
        answer = exchange(sock, "0003 0000 0006 01 04 0002 0001")
    assert struct.unpack(">H", answer[-2:])[0] == SourceStatus.OUTPUT_ON | SourceStatus.COMPLIANCE
    assert world.current_a("X") == 1.25


def test_unknown_fault_is_refused(emulator):
    with pytest.raises(ValueError, match="unknown fault 'melted'"):
        emulator.fault = "melted"
