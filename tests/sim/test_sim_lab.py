"""VirtualLab life cycle, options and presets, and the `gausslab sim` entry point."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from gausslab import cli
from gausslab.hardware.errors import InstrumentError
from gausslab.hardware.hp3458a import HP3458A
from gausslab.hardware.station import Station
from gausslab.sim import lab as lab_module
from gausslab.sim.lab import VirtualLab
from gausslab.sim.presets import get_preset
from gausslab.sim.world import World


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


def test_a_preset_lab_models_the_coil_system_and_writes_its_current_limit():
    preset = get_preset("niemegk")
    with VirtualLab(preset="niemegk", seed=2) as lab:
        assert lab.preset is preset
        assert lab.world.constants_nt_per_a == preset.true_constants_nt_per_a
        sources = lab.descriptor["current_sources"]
        assert {axis: s["max_current_a"] for axis, s in sources.items()} == dict.fromkeys(
            "XYZ", 0.5
        )
        with lab.open_station() as station:
            with pytest.raises(ValueError, match="software current limit of ±0.5 A"):
                station.current_sources["Y"].current_setpoint_a = 0.6
            assert lab.current_sources["Y"].setpoint_a == 0.0  # refused before sending
    with VirtualLab(preset="niemegk", max_current_a=0.3) as lab:
        assert lab.descriptor["current_sources"]["Z"]["max_current_a"] == 0.3


def test_the_default_lab_is_unchanged():
    lab = VirtualLab(seed=1)
    assert (lab.preset, lab.max_current_a) == (None, 2.0)
    with lab:
        descriptor = lab.descriptor
        assert sorted(descriptor) == ["clock", "current_sources", "magnetometer", "name"]
        assert {s["driver"] for s in descriptor["current_sources"].values()} == {"scpi"}


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"preset": "cern"}, "unknown preset 'cern'"),
        ({"preset": "ptb", "world": World(seed=1)}, "either world or preset"),
        ({"current_sources": "visa"}, "current_sources must be one of ('scpi', 'modbus')"),
        ({"ammeters": "k2000"}, "ammeters must be None or one of ('34401a', '3458a')"),
        ({"magnetometer_mode": "burst"}, "magnetometer_mode must be one of"),
    ],
)
def test_bad_lab_options_are_value_errors(options, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        VirtualLab(**options)


def test_gausslab_sim_passes_the_device_options(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(lab_module, "run_sim", lambda *args, **kwargs: calls.append(kwargs))
    descriptor = str(tmp_path / "station.json")
    cli.main(["sim", "--descriptor", descriptor])
    cli.main(
        ["sim", "--descriptor", descriptor, "--preset", "ptb", "--current-sources", "modbus"]
        + ["--ammeters", "3458a", "--fluxgate"]
    )
    defaults, chosen = (
        {k: call[k] for k in ("preset", "current_sources", "ammeters", "fluxgate")}
        for call in calls
    )
    assert defaults == {
        "preset": None,
        "current_sources": "scpi",
        "ammeters": None,
        "fluxgate": False,
    }
    assert chosen == {
        "preset": "ptb",
        "current_sources": "modbus",
        "ammeters": "3458a",
        "fluxgate": True,
    }


def test_gausslab_sim_refuses_an_unknown_preset(tmp_path):
    with pytest.raises(SystemExit, match="gausslab sim: unknown preset 'cern'"):
        cli.main(["sim", "--descriptor", str(tmp_path / "station.json"), "--preset", "cern"])
    assert not (tmp_path / "station.json").exists()


def test_run_sim_serves_every_device_of_a_preset_lab(tmp_path):
    path = tmp_path / "sim-station.json"
    child = subprocess.Popen(
        [sys.executable, "-m", "gausslab.sim.lab", "--descriptor", str(path)]
        + ["--preset", "pruhonice", "--current-sources", "modbus", "--ammeters", "3458a"]
        + ["--fluxgate", "--acceleration", "100"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == str(path)
        with Station.from_descriptor(path) as station:
            z = station.current_sources["Z"]
            assert z.max_current_a == 1.2  # Pruhonice's limit
            z.output_enabled = True
            z.current_setpoint_a = 0.7051  # Table 5
            assert station.measure_current_a("Z") == pytest.approx(0.7051, abs=1e-4)
            assert isinstance(station.ammeters["Z"].voltmeter, HP3458A)
            station.fluxgate.read_reading()
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=10) == 0
        assert not path.exists()
    finally:
        child.kill()
