"""Station.from_descriptor: opening drivers on real ptys and sockets, rejecting bad descriptors."""

from __future__ import annotations

import json
import re
import socket
import time
from datetime import UTC, datetime

import pytest

from gausslab.hardware.agilent34401a import Agilent34401A
from gausslab.hardware.clock import AcceleratedClock, RealClock
from gausslab.hardware.errors import InstrumentError
from gausslab.hardware.hp3458a import HP3458A
from gausslab.hardware.modbus_current_source import ModbusCurrentSource
from gausslab.hardware.station import Station
from gausslab.hardware.transport import SerialTransport
from gausslab.sim.modbus_source import ModbusCurrentSourceEmulator
from gausslab.sim.world import World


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


# -- Modbus sources, shunt ammeters, the fluxgate, the magnetometer's mode -----------------
OK_34401A = b'+0,"No error"\r\n'
PROLOGIX_VERSION = b"Prologix GPIB-USB Controller version 6.107\r\n"


def port_is_free(port: str) -> bool:
    """True when the port can be opened exclusively again (the station released it)."""
    try:
        SerialTransport(port).close()
    except InstrumentError:
        return False
    return True


def wait_received(peer, expected: bytes, timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while len(peer.received) < len(expected) and time.monotonic() < deadline:
        time.sleep(0.005)


@pytest.fixture
def more_peers(peers, make_peer):
    """Besides the magnetometer and sources: a 34401A, a Prologix controller, a fluxgate."""
    return {**peers, **{name: make_peer() for name in ("dmm", "gpib", "flux")}}


def with_ammeters_and_fluxgate(peers):
    """X over a 1 Ω shunt read by a 34401A; Y and Z over 0.1 Ω shunts read by two 3458As
    behind one Prologix; a fluxgate at 5 samples/s."""
    return descriptor(
        peers,
        ammeters={
            "X": {
                "voltmeter": {"driver": "34401a", "port": peers["dmm"].port, "timeout_s": 0.5},
                "shunt_ohm": 1.0,
                "u_shunt_ohm": 1e-5,
            },
            **{
                axis: {
                    "voltmeter": {
                        "driver": "3458a",
                        "port": peers["gpib"].port,
                        "gpib_address": address,
                        "timeout_s": 0.5,
                    },
                    "shunt_ohm": 0.1,
                    "u_shunt_ohm": 2e-6,
                }
                for axis, address in (("Y", 23), ("Z", 24))
            },
        },
        fluxgate={"driver": "fluxgate", "port": peers["flux"].port, "rate_hz": 5.0},
    )


def script_34401a_setup(peer) -> bytes:
    """1.5 A over 1 Ω: the 10 V range, at NPLC 10 (resolution 1e-6 of the range)."""
    exchanges = [
        (b"SYST:REM\n", None),
        (b"*RST\n", None),
        (b"*CLS\n", None),
        (b"CONF:VOLT:DC 10,1E-05\n", None),
        (b"SYST:ERR?\n", OK_34401A),
        (b"VOLT:DC:NPLC 10\n", None),
        (b"SYST:ERR?\n", OK_34401A),
        (b"TRIG:SOUR BUS\n", None),
        (b"SYST:ERR?\n", OK_34401A),
    ]
    peer.script(*exchanges)
    return b"".join(line for line, _ in exchanges)


def script_prologix_setup(peer) -> bytes:
    """One controller set up once, then a 3458A at 23 and one at 24 (1.5 A × 0.1 Ω: 1 V range)."""
    exchanges = [
        (b"++savecfg 0\n", None),
        (b"++mode 1\n", None),
        (b"++auto 0\n", None),
        (b"++eoi 1\n", None),
        (b"++eos 2\n", None),
        (b"++eot_enable 0\n", None),
        (b"++read_tmo_ms 1000\n", None),
        (b"++ver\n", PROLOGIX_VERSION),
    ]
    for address in (b"23", b"24"):
        exchanges += [
            (b"++addr " + address + b"\n", None),
            *[
                (line, None)
                for line in (
                    b"PRESET NORM\n",
                    b"END ALWAYS\n",
                    b"OFORMAT ASCII\n",
                    b"FUNC DCV,1\n",
                    b"NPLC 10\n",
                    b"AZERO ON\n",
                    b"NRDGS 1,AUTO\n",
                    b"TARM AUTO\n",
                    b"TRIG HOLD\n",
                    b"ERR?\n",
                )
            ],
            (b"++read eoi\n", b"0\r\n"),
        ]
    peer.script(*exchanges)
    return b"".join(line for line, _ in exchanges)


def script_safe_state(peers, axes=("X", "Y", "Z")) -> None:
    for axis in axes:
        peers[axis].script(
            (b"SOUR:CURR 0.000000\n", None),
            (b"SYST:ERR?\n", b'0,"No error"\n'),
            (b"OUTP OFF\n", None),
            (b"SYST:ERR?\n", b'0,"No error"\n'),
        )


def test_ammeters_set_up_their_meters_share_one_prologix_and_measure_over_the_shunt(more_peers):
    peers = more_peers
    dmm_setup = script_34401a_setup(peers["dmm"])
    gpib_setup = script_prologix_setup(peers["gpib"])
    with Station.from_descriptor(with_ammeters_and_fluxgate(peers)) as station:
        assert peers["dmm"].received == dmm_setup
        assert peers["gpib"].received == gpib_setup  # one controller set-up for both meters
        assert peers["dmm"].unexpected == peers["gpib"].unexpected == []
        x, y, z = (station.ammeters[axis] for axis in ("X", "Y", "Z"))
        assert isinstance(x.voltmeter, Agilent34401A)
        assert isinstance(y.voltmeter, HP3458A) and isinstance(z.voltmeter, HP3458A)
        assert y.voltmeter.transport.adapter is z.voltmeter.transport.adapter
        assert (x.resistance_ohm, x.u_resistance_ohm) == (1.0, 1e-5)
        assert (y.name, y.voltmeter.name) == ("ammeter Y", "3458A Y")

        peers["dmm"].script(
            (b"INIT\n", None), (b"*TRG\n", None), (b"FETC?\n", b"+9.50000123E-01\r\n")
        )
        assert station.measure_current_a("X") == pytest.approx(0.950000123, abs=1e-12)
        peers["gpib"].received = b""
        peers["gpib"].script(
            (b"++addr 23\n", None),
            (b"TRIG SGL\n", None),
            (b"++read eoi\n", b"-6.000000412E-02\r\n"),
        )
        assert station.measure_current_a("Y") == pytest.approx(-0.6000000412, abs=1e-12)
        assert peers["gpib"].received == b"++addr 23\nTRIG SGL\n++read eoi\n"

        peers["flux"].send(b"+018812.34 -000015.20 +045390.55\r\n")
        assert station.fluxgate.rate_hz == 5.0
        assert station.fluxgate.read_reading().field_nt == (18812.34, -15.2, 45390.55)
        script_safe_state(peers)
    assert all(port_is_free(peers[name].port) for name in ("dmm", "gpib", "flux"))


def test_an_axis_without_ammeter_measures_the_sources_readback(more_peers):
    peers = more_peers
    data = with_ammeters_and_fluxgate(peers)
    del data["ammeters"]["Y"], data["ammeters"]["Z"]
    script_34401a_setup(peers["dmm"])
    station = Station.from_descriptor(data)
    try:
        peers["Z"].script((b"MEAS:CURR?\n", b"+4.00012E-01\n"))
        assert station.measure_current_a("Z") == 0.400012
        with pytest.raises(ValueError, match="no current source on axis 'W'"):
            station.measure_current_a("W")
    finally:
        station.close()


def test_no_ammeters_or_fluxgate_by_default(peers):
    station = Station.from_descriptor(descriptor(peers))
    try:
        assert station.ammeters == {}
        assert station.fluxgate is None
        assert station.magnetometer.mode == "continuous"
    finally:
        station.close()


def test_a_triggered_magnetometer_asks_for_each_reading(peers):
    data = descriptor(peers)
    del data["clock"]  # the real clock: the reading below is stamped now
    data["magnetometer"]["mode"] = "triggered"
    station = Station.from_descriptor(data)
    try:
        now = datetime.now(UTC)
        line = f"{now:%H%M%S}.{now.microsecond // 100_000} 48532.17 99\r\n".encode("ascii")
        peers["mag"].script((b"T\r\n", line))
        assert station.magnetometer.read_reading().field_nt == 48532.17
        assert peers["mag"].received == b"T\r\n"
    finally:
        station.close()


@pytest.fixture
def modbus_source():
    world = World(seed=3, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)
    clock = AcceleratedClock(time.time(), datetime(2026, 3, 1, 1, 0, tzinfo=UTC), 200.0)
    emulator = ModbusCurrentSourceEmulator(world, clock, "X", compliance_a=2.2)
    emulator.start()
    yield emulator
    emulator.stop()


def with_modbus_x(peers, emulator, **section):
    data = descriptor(peers)
    data["current_sources"]["X"] = {
        "driver": "modbus",
        "host": emulator.host,
        "port": emulator.port,
        "device_id": 1,
        "max_current_a": 1.5,
        "watchdog_s": 1.5,
        "timeout_s": 0.5,
        **section,
    }
    return data


def test_a_modbus_source_is_armed_and_left_at_zero_with_its_heartbeat_stopped(peers, modbus_source):
    with Station.from_descriptor(with_modbus_x(peers, modbus_source)) as station:
        source = station.current_sources["X"]
        assert isinstance(source, ModbusCurrentSource)
        assert (source.name, source.max_current_a, source.timeout) == ("current source X", 1.5, 0.5)
        assert modbus_source.watchdog_ms == 1500
        assert source.heartbeat_running
        source.output_enabled = True
        source.current_setpoint_a = 0.95
        assert modbus_source.output_on and modbus_source.setpoint_a == pytest.approx(0.95)
        script_safe_state(peers, ("Y", "Z"))
    assert (modbus_source.setpoint_a, modbus_source.output_on) == (0.0, False)
    # zero first, then the output off (function codes 16 and 5)
    assert list(modbus_source.writes)[-2:] == [(16, 0, [0, 0]), (5, 0, [False])]
    assert not source.heartbeat_running
    assert modbus_source.trips == 0


def test_a_modbus_source_without_watchdog_starts_no_heartbeat(peers, modbus_source):
    station = Station.from_descriptor(with_modbus_x(peers, modbus_source, watchdog_s=None))
    try:
        assert not station.current_sources["X"].heartbeat_running
        assert modbus_source.watchdog_ms == 0  # left as the device had it
    finally:
        station.close()


def test_unreachable_modbus_source_closes_the_ports_already_opened(peers):
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    data = descriptor(peers)
    data["current_sources"]["Z"] = {
        "driver": "modbus",
        "host": "127.0.0.1",
        "port": port,
        "max_current_a": 1.5,
    }
    with pytest.raises(InstrumentError, match="current source Z: cannot connect"):
        Station.from_descriptor(data)
    assert all(port_is_free(peers[name].port) for name in ("mag", "X", "Y"))


def test_a_meter_refusing_its_setting_is_a_value_error_and_releases_the_ports(more_peers):
    data = with_ammeters_and_fluxgate(more_peers)
    data["ammeters"]["X"]["voltmeter"]["range_v"] = 5
    with pytest.raises(ValueError, match=r"ammeter X voltmeter: 34401A X: DCV range 5 V"):
        Station.from_descriptor(data)
    assert more_peers["dmm"].received == b""  # refused before sending anything
    assert all(port_is_free(more_peers[name].port) for name in ("mag", "X", "Y", "Z", "dmm"))


def _ammeter(data, axis):
    return data["ammeters"][axis]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["magnetometer"].update(mode="burst"), "magnetometer mode 'burst' unknown"),
        (
            lambda d: d["current_sources"]["X"].update(driver="visa"),
            "current source X driver 'visa' unknown (use 'scpi' or 'modbus')",
        ),
        (
            lambda d: d["current_sources"].update(X={"driver": "modbus", "max_current_a": 1.0}),
            "current source X needs exactly one of 'host' (Modbus TCP) and 'serial_port'",
        ),
        (
            lambda d: d["current_sources"].update(
                X={"driver": "modbus", "host": "h", "serial_port": "/dev/x", "max_current_a": 1}
            ),
            "current source X needs exactly one of 'host'",
        ),
        (
            lambda d: d["current_sources"].update(X={"driver": "modbus", "host": "h"}),
            "current source X lacks 'max_current_a'",
        ),
        (
            lambda d: d["current_sources"].update(
                X={"driver": "modbus", "serial_port": "/dev/x", "parity": "M", "max_current_a": 1}
            ),
            "current source X parity 'M' unknown",
        ),
        (
            lambda d: d["current_sources"].update(
                X={"driver": "modbus", "host": "h", "device_id": 300, "max_current_a": 1}
            ),
            "current source X 'device_id' must be an integer 0-247, got 300",
        ),
        (
            lambda d: d["current_sources"].update(
                X={"driver": "modbus", "host": "h", "port": 0, "max_current_a": 1}
            ),
            "current source X 'port' must be an integer 1-65535, got 0",
        ),
        (
            lambda d: d["current_sources"].update(
                X={"driver": "modbus", "host": "h", "watchdog_s": -1, "max_current_a": 1}
            ),
            "current source X 'watchdog_s' must be a number ≥ 0, got -1",
        ),
        (
            lambda d: d["current_sources"]["Y"].update(max_current_a="2"),
            "current source Y 'max_current_a' must be a number > 0, got '2'",
        ),
        (lambda d: _ammeter(d, "X").pop("voltmeter"), "ammeter X lacks 'voltmeter'"),
        (lambda d: _ammeter(d, "X").pop("u_shunt_ohm"), "ammeter X lacks 'u_shunt_ohm'"),
        (
            lambda d: _ammeter(d, "X").update(shunt_ohm=0),
            "ammeter X 'shunt_ohm' must be a number > 0, got 0",
        ),
        (
            lambda d: _ammeter(d, "Y").update(u_shunt_ohm=-1e-6),
            "ammeter Y 'u_shunt_ohm' must be a number ≥ 0",
        ),
        (
            lambda d: _ammeter(d, "X")["voltmeter"].update(driver="k2000"),
            "ammeter X voltmeter driver 'k2000' unknown (use '34401a' or '3458a')",
        ),
        (
            lambda d: _ammeter(d, "Y")["voltmeter"].pop("gpib_address"),
            "ammeter Y voltmeter lacks 'gpib_address'",
        ),
        (
            lambda d: _ammeter(d, "Y")["voltmeter"].update(gpib_address=31),
            "ammeter Y voltmeter 'gpib_address' must be an integer 0-30, got 31",
        ),
        (
            lambda d: _ammeter(d, "Z")["voltmeter"].update(gpib_address=23),
            "ammeter Y and ammeter Z are both at GPIB address 23",
        ),
        (
            lambda d: _ammeter(d, "Z")["voltmeter"].pop("port"),
            "ammeter Z voltmeter lacks 'port'",
        ),
        (
            lambda d: _ammeter(d, "Z")["voltmeter"].update(nplc=100),
            "ammeter Z voltmeter: a reading takes 4 s, longer than a Prologix controller waits",
        ),
        (
            lambda d: _ammeter(d, "X").update(shunt_ohm=1000),
            "ammeter X voltmeter: max_current_a × shunt_ohm = 1500 V exceeds the largest",
        ),
        (
            lambda d: d["ammeters"].update(W=d["ammeters"]["X"]),
            "ammeter 'W' has no current source on that axis",
        ),
        (
            lambda d: _ammeter(d, "X")["voltmeter"].update(port=d["magnetometer"]["port"]),
            "is used by both magnetometer and ammeter X",
        ),
        (
            lambda d: d["fluxgate"].update(port=d["ammeters"]["Y"]["voltmeter"]["port"]),
            "is used by both ammeter Y and ammeter Z and fluxgate",
        ),
        (lambda d: d["fluxgate"].update(driver="mag03"), "fluxgate driver 'mag03' unknown"),
        (lambda d: d["fluxgate"].pop("port"), "fluxgate lacks 'port'"),
        (lambda d: d["fluxgate"].update(rate_hz=0), "fluxgate 'rate_hz' must be a number > 0"),
        (lambda d: d.update(ammeters=["X"]), "ammeters must be an object"),
    ],
)
def test_bad_device_sections_are_value_errors_before_any_port_opens(more_peers, change, message):
    data = with_ammeters_and_fluxgate(more_peers)
    change(data)
    with pytest.raises(ValueError, match=re.escape(message)):
        Station.from_descriptor(data)
    assert all(peer.received == b"" for peer in more_peers.values())
    assert all(port_is_free(peer.port) for peer in more_peers.values())
