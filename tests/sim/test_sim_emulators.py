"""Emulated instruments through the real drivers and, for the bytes, raw ports."""

from __future__ import annotations

import itertools
import json
import re
import statistics
import subprocess
import sys
import time
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from gausslab.hardware.errors import (
    InstrumentError,
    InstrumentRejected,
    InstrumentTimeout,
    MalformedResponse,
)
from gausslab.hardware.station import Station
from gausslab.hardware.transport import SerialTransport
from gausslab.sim.lab import VirtualLab

OK = b'0,"No error"\n'


def ask_raw(port: SerialTransport, command: bytes) -> bytes:
    port.write(command)
    return port.read_line(1.0)


def test_magnetometer_line_bytes_and_grid(quiet_lab):
    port = SerialTransport(quiet_lab.magnetometer.port)
    try:
        port.read_line(1.0, b"\r\n")  # may be a tail: the port opened mid-stream
        lines = [port.read_line(1.0, b"\r\n") for _ in range(3)]
    finally:
        port.close()
    for line in lines:
        assert re.fullmatch(rb"\d{6}\.\d \d{5}\.\d{2} 99\r\n", line), line
    times = [datetime.strptime(line[:8].decode(), "%H%M%S.%f") for line in lines]
    assert [(b - a).total_seconds() for a, b in itertools.pairwise(times)] == [3.0, 3.0]


def test_current_source_answers_exact_bytes(quiet_lab):
    port = SerialTransport(quiet_lab.current_sources["X"].port)
    try:
        assert ask_raw(port, b"*IDN?\n") == b"GAUSSLAB,VCS-2A,SIM-X,0.1.0\n"
        assert ask_raw(port, b"SOUR:CURR?\n") == b"+0.00000E+00\n"
        assert ask_raw(port, b"OUTP?\n") == b"0\n"
        port.write(b"SOUR:CURR 0.950000\n")
        port.write(b"OUTP ON\n")
        assert ask_raw(port, b"SYST:ERR?\n") == OK
        assert ask_raw(port, b"SOUR:CURR?\n") == b"+9.50000E-01\n"
        assert ask_raw(port, b"OUTP?\n") == b"1\n"
        assert re.fullmatch(rb"\+9\.500\d\dE-01\n", ask_raw(port, b"MEAS:CURR?\n"))
        port.write(b"SOUR:CURR 2.300000\n")  # beyond the 2.2 A compliance
        port.write(b"BOGUS 1\n")
        port.write(b"SOUR:CURR one\n")
        assert ask_raw(port, b"SYST:ERR?\n") == b'-222,"Data out of range"\n'
        assert ask_raw(port, b"SYST:ERR?\n") == b'-113,"Undefined header"\n'
        assert ask_raw(port, b"SYST:ERR?\n") == b'-104,"Data type error"\n'
        assert ask_raw(port, b"SYST:ERR?\n") == OK
        assert ask_raw(port, b"SOUR:CURR?\n") == b"+9.50000E-01\n"  # unchanged by -222
    finally:
        port.close()


def test_plus_095_a_on_x_gives_the_model_field(quiet_lab, station):
    source = station.current_sources["X"]
    source.output_enabled = True
    source.current_setpoint_a = 0.95
    switched = station.clock.now()
    station.magnetometer.flush()
    readings = []
    while len(readings) < 8:
        reading = station.magnetometer.read_reading()
        if reading.time > switched:  # not one taken before the switch
            readings.append(reading)
    actual_current = quiet_lab.world.current_a("X")
    # The emulated source's gain/offset error makes the true current differ from the setpoint ...
    assert actual_current != 0.95 and actual_current == pytest.approx(0.95, abs=1e-4)
    # ... and its ammeter shows it.
    assert source.current_a == pytest.approx(actual_current, abs=5e-6)
    for reading in readings:
        expected = quiet_lab.world.total_field_nt(reading.time)
        assert reading.quality == 99
        # magnetometer noise 0.05 nT, current noise 1 µA·46498 nT/A ≈ 0.05 nT: 6σ ≈ 0.45 nT
        assert reading.field_nt == pytest.approx(expected, abs=0.45)
    mean = np.mean([r.field_nt for r in readings])
    expected_mean = np.mean([quiet_lab.world.total_field_nt(r.time) for r in readings])
    assert mean == pytest.approx(expected_mean, abs=0.1)
    assert mean == pytest.approx(77_634.7, abs=5)


def test_output_off_means_no_coil_current(quiet_lab, station):
    source = station.current_sources["Y"]
    source.current_setpoint_a = 0.5
    assert quiet_lab.world.current_a("Y") == 0.0
    source.output_enabled = True
    assert quiet_lab.world.current_a("Y") == pytest.approx(0.5, abs=1e-4)
    source.output_enabled = False
    assert quiet_lab.world.current_a("Y") == 0.0


def test_software_limit_refusal_sends_no_bytes(quiet_lab, station):
    emulator = quiet_lab.current_sources["Z"]
    with pytest.raises(ValueError, match=r"software current limit of ±2 A"):
        station.current_sources["Z"].current_setpoint_a = 2.1
    time.sleep(0.1)
    assert list(emulator.received) == []
    assert emulator.setpoint_a == 0.0


def test_hardware_compliance_rejects_with_minus_222(quiet_lab):
    descriptor = quiet_lab.descriptor
    descriptor["current_sources"]["X"]["max_current_a"] = 5.0  # a wrongly configured software limit
    with Station.from_descriptor(descriptor) as station:
        with pytest.raises(InstrumentRejected, match="-222") as info:
            station.current_sources["X"].current_setpoint_a = 3.0
        assert info.value.code == -222
    assert quiet_lab.current_sources["X"].setpoint_a == 0.0
    assert quiet_lab.world.current_a("X") == 0.0


def energise(station: Station, currents: dict[str, float]) -> None:
    for axis, current in currents.items():
        station.current_sources[axis].output_enabled = True
        station.current_sources[axis].current_setpoint_a = current


def test_safe_state_after_a_source_stops_responding(quiet_lab, station):
    energise(station, {"X": 0.95, "Y": -0.95, "Z": 1.0})
    quiet_lab.inject_fault("current_source X", "no_response")
    for source in station.current_sources.values():
        source.timeout = 0.2
    started = time.monotonic()
    assert station.safe_state() is False  # never raises
    assert time.monotonic() - started < 2.0
    for axis in ("Y", "Z"):
        assert (
            quiet_lab.current_sources[axis].setpoint_a,
            quiet_lab.current_sources[axis].output_on,
        ) == (0.0, False)
        assert quiet_lab.world.current_a(axis) == 0.0
    assert quiet_lab.current_sources["X"].output_on  # the dead source did not hear it
    quiet_lab.clear_fault("current_source X")
    assert station.safe_state() is True
    assert quiet_lab.world.current_a("X") == 0.0


def test_leaving_the_station_after_an_exception_de_energises_every_coil(quiet_lab):
    with (
        pytest.raises(RuntimeError, match="acquisition failed"),
        quiet_lab.open_station() as station,
    ):
        energise(station, {"X": 0.95, "Y": 0.95, "Z": -0.2})
        assert quiet_lab.world.current_a("Z") != 0.0
        raise RuntimeError("acquisition failed")
    for axis, emulator in quiet_lab.current_sources.items():
        assert (emulator.setpoint_a, emulator.output_on) == (0.0, False), axis
        assert quiet_lab.world.current_a(axis) == 0.0


def test_garbage_answer_from_a_source(quiet_lab, station):
    quiet_lab.inject_fault("current_source Y", "garbage")
    with pytest.raises(MalformedResponse, match=r"xfe#\?E\+"):
        station.current_sources["Y"].current_a  # noqa: B018


def test_silent_magnetometer_times_out_then_recovers(quiet_lab, station):
    station.magnetometer.read_reading()
    quiet_lab.inject_fault("magnetometer", "silent")
    time.sleep(0.03)
    station.magnetometer.flush()
    with pytest.raises(
        InstrumentTimeout, match=r"GSM-19 sent no reading within 0\.1 s \(received b''\)"
    ):
        station.magnetometer.read_reading(timeout=0.1)
    quiet_lab.clear_fault("magnetometer")
    assert station.magnetometer.read_reading().quality == 99


def test_garbage_and_low_quality_magnetometer(quiet_lab, station):
    station.magnetometer.read_reading()
    quiet_lab.inject_fault("magnetometer", "garbage")
    station.magnetometer.flush()
    with pytest.raises(MalformedResponse, match=r"19#5\\x0012\.3"):
        for _ in range(2):  # the first bad line after a flush is dropped as a possible tail
            station.magnetometer.read_reading()
    quiet_lab.inject_fault("magnetometer", "low_quality")
    station.magnetometer.flush()
    assert [station.magnetometer.read_reading().quality for _ in range(3)] == [20, 20, 20]


def test_ambient_disturbance_shifts_the_field(quiet_lab, station):
    mag = station.magnetometer
    mag.flush()
    before = np.mean([mag.read_reading().field_nt for _ in range(3)])
    quiet_lab.inject_fault("ambient", "disturbance")
    mag.flush()
    mag.read_reading()
    after = np.mean([mag.read_reading().field_nt for _ in range(3)])
    assert after - before == pytest.approx(50.0, abs=0.5)
    quiet_lab.clear_fault("ambient")


def test_unknown_faults_and_devices(quiet_lab):
    with pytest.raises(ValueError, match="unknown fault 'melted'"):
        quiet_lab.inject_fault("magnetometer", "melted")
    with pytest.raises(ValueError, match="unknown device 'current_source W'"):
        quiet_lab.inject_fault("current_source W", "no_response")
    with pytest.raises(ValueError, match="ambient: unknown fault"):
        quiet_lab.inject_fault("ambient", "silent")


def test_a_second_station_cannot_open_the_same_instruments(quiet_lab, station):
    with pytest.raises(InstrumentError, match="cannot open serial port"):
        quiet_lab.open_station()


def test_readings_dated_across_midnight():
    # 20x so that the first reading surely comes before midnight, even on a loaded machine.
    epoch = datetime(2026, 3, 1, 23, 59, 45, tzinfo=UTC)
    with VirtualLab(seed=1, acceleration=20, epoch_sim=epoch) as lab, lab.open_station() as station:
        readings = [station.magnetometer.read_reading() for _ in range(10)]
    times = [r.time for r in readings]
    assert {b - a for a, b in itertools.pairwise(times)} == {timedelta(seconds=3)}
    assert times[0].date() == epoch.date()
    assert times[-1].date() == epoch.date() + timedelta(days=1)


def test_fast_cycle_is_kept_up_with():
    # 0.3 s cycle at 100x: a line every 3 ms of wall time.
    lab = VirtualLab(seed=2, acceleration=100, magnetometer_cycle_s=0.3)
    with lab, lab.open_station() as station:
        station.magnetometer.flush()
        readings, lags = [], []
        for _ in range(300):
            readings.append(station.magnetometer.read_reading())
            lags.append((station.clock.now() - readings[-1].time).total_seconds())
    assert {b.time - a.time for a, b in itertools.pairwise(readings)} == {timedelta(seconds=0.3)}
    assert lab.magnetometer.dropped == 0
    assert statistics.median(lags) < 0.3  # sim seconds: no backlog built up


def test_a_worker_in_another_process_opens_the_station_from_the_descriptor_file(
    quiet_lab, tmp_path
):
    path = quiet_lab.write_descriptor(tmp_path / "station.json")
    worker = (
        "import json, sys\n"
        "from gausslab.hardware.station import Station\n"
        "with Station.from_descriptor(sys.argv[1]) as station:\n"
        "    x = station.current_sources['X']\n"
        "    x.output_enabled = True\n"
        "    x.current_setpoint_a = 0.5\n"
        "    station.magnetometer.flush()\n"
        "    r = station.magnetometer.read_reading()\n"
        "    print(json.dumps([r.time.isoformat(), r.field_nt, x.current_a]))\n"
        "    sys.stdout.flush()\n"
        "    sys.stdin.readline()\n"  # hold the current until the parent has looked
    )
    child = subprocess.Popen(
        [sys.executable, "-c", worker, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        time_iso, field_nt, current_a = json.loads(child.stdout.readline())
        assert quiet_lab.world.current_a("X") == pytest.approx(0.5, abs=1e-4)
        assert current_a == pytest.approx(0.5, abs=1e-4)
        reading_time = datetime.fromisoformat(time_iso)
        # Both processes derive the same simulated time from the descriptor's clock.
        assert timedelta(0) <= quiet_lab.clock.now() - reading_time < timedelta(seconds=300)
        assert field_nt == pytest.approx(quiet_lab.world.total_field_nt(reading_time), abs=0.45)
        child.stdin.write("\n")
        child.stdin.flush()
        assert child.wait(timeout=30) == 0
    finally:
        child.kill()
    assert quiet_lab.world.current_a("X") == 0.0  # the worker's station left the safe state


def test_descriptor_file_is_json_with_every_port(quiet_lab, tmp_path):
    path = quiet_lab.write_descriptor(tmp_path / "nested" / "station.json")
    data = json.loads(path.read_text())
    assert data == quiet_lab.descriptor
    assert data["magnetometer"]["port"].startswith("/dev/pts/")
    assert data["clock"]["epoch_sim"] == "2026-03-01T01:00:00.000000Z"
    assert data["clock"]["acceleration"] == 200.0
    assert {s["max_current_a"] for s in data["current_sources"].values()} == {2.0}
