"""VirtualLab life cycle and the `gausslab sim` entry point."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from gausslab.hardware.errors import InstrumentError
from gausslab.hardware.station import Station
from gausslab.sim.lab import VirtualLab


def test_descriptor_needs_a_started_lab_and_start_is_once():
    lab = VirtualLab(seed=1)
    with pytest.raises(RuntimeError, match="start the virtual lab first"):
        lab.descriptor  # noqa: B018
    with lab, pytest.raises(RuntimeError, match="already started"):
        lab.start()


def test_drivers_fail_cleanly_once_the_lab_stops():
    lab = VirtualLab(seed=1).start()
    station = lab.open_station()
    try:
        station.magnetometer.read_reading()
        lab.stop()
        with pytest.raises(InstrumentError):  # once lines already buffered are read
            for _ in range(100):
                station.magnetometer.read_reading(timeout=1.0)
        started = time.monotonic()
        assert station.safe_state() is False  # never raises, does not hang
        assert time.monotonic() - started < 3.0
    finally:
        station.close()


def test_run_sim_serves_a_station_until_sigterm(tmp_path):
    path = tmp_path / "sim-station.json"
    child = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gausslab.sim.lab",
            "--descriptor",
            str(path),
            "--seed",
            "5",
            "--acceleration",
            "100",
            "--cycle",
            "0.5",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == str(path)
        with Station.from_descriptor(path) as station:
            assert station.clock.acceleration == 100
            assert station.magnetometer.cycle_s == 0.5
            assert station.current_sources["Z"].id == "GAUSSLAB,VCS-2A,SIM-Z,0.1.0"
            first, second = station.magnetometer.read_reading(), station.magnetometer.read_reading()
            assert (second.time - first.time).total_seconds() == 0.5
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=10) == 0
        assert not path.exists()  # no stale descriptor pointing at closed ptys
    finally:
        child.kill()
