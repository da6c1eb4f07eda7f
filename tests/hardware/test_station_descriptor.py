"""Station.from_descriptor: opening drivers on real ptys and rejecting bad descriptors."""

from __future__ import annotations

import json

import pytest

from gausslab.hardware.clock import AcceleratedClock, RealClock
from gausslab.hardware.errors import InstrumentError
from gausslab.hardware.station import Station


@pytest.fixture
def peers(make_peer):
    return {name: make_peer() for name in ("mag", "X", "Y", "Z")}


def descriptor(peers, **overrides):
    data = {
        "name": "bench",
        "clock": {"epoch_wall": 1.0e9, "epoch_sim": "2026-03-01T01:00:00Z", "acceleration": 200},
        "magnetometer": {
            "driver": "gsm19",
            "port": peers["mag"].port,
            "baudrate": 9600,
            "cycle_s": 0.3,
        },
        "current_sources": {
            axis: {
                "driver": "scpi",
                "port": peers[axis].port,
                "max_current_a": 1.5,
                "timeout_s": 0.2,
            }
            for axis in ("X", "Y", "Z")
        },
    }
    data.update(overrides)
    return data


def test_opens_every_driver_from_a_json_file(peers, tmp_path):
    path = tmp_path / "station.json"
    path.write_text(json.dumps(descriptor(peers)))
    with Station.from_descriptor(path) as station:
        assert station.name == "bench"
        assert isinstance(station.clock, AcceleratedClock)
        assert station.clock.acceleration == 200
        assert station.magnetometer.cycle_s == 0.3
        assert sorted(station.current_sources) == ["X", "Y", "Z"]
        assert station.current_sources["Y"].max_current_a == 1.5
        assert station.current_sources["Y"].timeout == 0.2
        assert station.current_sources["Z"].name == "current source Z"
        for axis in ("X", "Y", "Z"):
            peers[axis].script(
                (b"SOUR:CURR 0.000000\n", None),
                (b"SYST:ERR?\n", b'0,"No error"\n'),
                (b"OUTP OFF\n", None),
                (b"SYST:ERR?\n", b'0,"No error"\n'),
            )
    # Leaving the block put every source in its safe state.
    for axis in ("X", "Y", "Z"):
        assert peers[axis].received == b"SOUR:CURR 0.000000\nSYST:ERR?\nOUTP OFF\nSYST:ERR?\n"
    assert peers["mag"].received == b""


def test_no_clock_section_means_the_real_clock(peers):
    data = descriptor(peers)
    del data["clock"]
    station = Station.from_descriptor(data)
    try:
        assert isinstance(station.clock, RealClock)
    finally:
        station.close()


def test_safe_state_reports_a_dead_source_without_raising(peers):
    station = Station.from_descriptor(descriptor(peers))
    try:
        for axis in ("X", "Y"):  # Z stays silent
            peers[axis].script(
                (b"SOUR:CURR 0.000000\n", None),
                (b"SYST:ERR?\n", b'0,"No error"\n'),
                (b"OUTP OFF\n", None),
                (b"SYST:ERR?\n", b'0,"No error"\n'),
            )
        assert station.safe_state() is False
        assert peers["Z"].received.startswith(b"SOUR:CURR 0.000000\n")
    finally:
        station.close()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["magnetometer"].update(driver="gsm90"), "driver 'gsm90' unknown"),
        (
            lambda d: d["current_sources"]["X"].pop("max_current_a"),
            "current source X lacks 'max_current_a'",
        ),
        (
            lambda d: d["current_sources"].update(W=d["current_sources"]["X"]),
            "unknown coil axis 'W'",
        ),
        (lambda d: d.pop("magnetometer"), "station lacks 'magnetometer'"),
        (lambda d: d["current_sources"]["Y"].pop("port"), "current source Y lacks 'port'"),
    ],
)
def test_bad_descriptor_is_a_value_error(peers, change, message):
    data = descriptor(peers)
    change(data)
    with pytest.raises(ValueError, match=message):
        Station.from_descriptor(data)


def test_unopenable_port_closes_the_ports_already_opened(peers):
    data = descriptor(peers)
    data["current_sources"]["Z"]["port"] = "/dev/nonexistent-gausslab"
    with pytest.raises(InstrumentError, match="nonexistent-gausslab"):
        Station.from_descriptor(data)
    # The magnetometer, X and Y ports were released (they are locked while open).
    Station.from_descriptor(descriptor(peers)).close()
