"""Emulated shunt voltmeters through the real drivers, on real ptys, against a World."""

from __future__ import annotations

import re
import statistics
import time
from datetime import UTC, datetime, timedelta

import pytest

from gausslab.hardware.agilent34401a import Agilent34401A
from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.hp3458a import HP3458A
from gausslab.hardware.prologix import PrologixAdapter, PrologixGpib
from gausslab.hardware.shunt import InputOverload, ShuntAmmeter
from gausslab.hardware.transport import SerialTransport
from gausslab.sim.voltmeters import (
    Agilent34401AEmulator,
    GpibDevice,
    HP3458AEmulator,
    PrologixEmulator,
    scpi_header,
)
from gausslab.sim.world import World

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)
NOISE_V = 0.5e-6


@pytest.fixture
def world() -> World:
    return World(seed=7, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)


@pytest.fixture
def clock() -> AcceleratedClock:
    return AcceleratedClock(time.time(), EPOCH_SIM, 200.0)


@pytest.fixture
def gpib_lab(world, clock):
    """Two 3458As (X at 22 over 0.1 Ω, Z at 23 over 1 Ω) behind one emulated Prologix."""
    x = HP3458AEmulator(world, clock, "X", shunt_ohm=0.1, noise_v=NOISE_V, seed=1)
    z = HP3458AEmulator(world, clock, "Z", shunt_ohm=1.0, noise_v=NOISE_V, seed=2)
    prologix = PrologixEmulator({22: x, 23: z})
    prologix.start()
    adapter = PrologixAdapter(SerialTransport(prologix.port), read_timeout_ms=150, timeout=1.0)
    meters = {
        "X": HP3458A(PrologixGpib(adapter, 22), name="3458A X", timeout=0.3),
        "Z": HP3458A(PrologixGpib(adapter, 23), name="3458A Z", timeout=0.3),
    }
    yield prologix, {"X": x, "Z": z}, meters
    for meter in meters.values():
        meter.close()
    prologix.stop()


@pytest.fixture
def serial_lab(world, clock):
    emulator = Agilent34401AEmulator(world, clock, "Y", shunt_ohm=1.0, noise_v=NOISE_V, seed=3)
    emulator.start()
    dmm = Agilent34401A(SerialTransport(emulator.port), name="34401A Y", timeout=0.25)
    yield emulator, dmm
    dmm.close()
    emulator.stop()


def assert_readings_follow_the_world(world, emulator, axis, currents_a, u_a):
    """Each current read is the world's current at its reading's time, within 6 σ."""
    readings = list(emulator.readings)[-len(currents_a) :]
    assert len(readings) == len(currents_a)
    for (t, _), current_a in zip(readings, currents_a, strict=True):
        assert current_a == pytest.approx(world.current_a(axis, t), abs=6 * u_a)


# -- 3458A behind the Prologix -------------------------------------------------------------
def test_3458a_measures_the_coil_current_through_the_shunt(world, gpib_lab):
    prologix, emulators, meters = gpib_lab
    world.set_current("X", 0.95)
    meters["X"].configure_dcv(0.1, nplc=10)
    assert meters["X"].id == "HP3458A"
    ammeter = ShuntAmmeter(meters["X"], 0.1, 2e-6, name="shunt X")
    currents = [ammeter.read_current_a() for _ in range(20)]
    u_a = NOISE_V / 0.1  # 5 µA
    assert_readings_follow_the_world(world, emulators["X"], "X", currents, u_a)
    assert statistics.fmean(currents) == pytest.approx(0.95, abs=5 * u_a / 20**0.5)
    assert statistics.stdev(currents) == pytest.approx(u_a, rel=0.5)
    # The meter heard plain HP-ML; the controller heard ++addr once for all of it.
    assert b"FUNC DCV,0.1\n" in emulators["X"].received
    assert list(emulators["X"].received).count(b"TRIG SGL\n") == 20
    assert [line for line in prologix.received if line.startswith(b"++addr")] == [b"++addr 22\n"]
    assert ammeter.u_current_from_resistance_a(0.95) == pytest.approx(0.95 * 2e-5)


def test_the_reading_is_taken_at_the_simulated_time_of_the_trigger(world, clock, gpib_lab):
    _, emulators, meters = gpib_lab
    meter = meters["X"]
    meter.configure_dcv(0.1, nplc=1)
    switch = clock.now() + timedelta(seconds=100)  # 0.5 s of wall time at 200x
    world.set_current("X", 0.95, at=switch)
    before = meter.read_voltage_v()
    taken_before = emulators["X"].readings[-1][0]
    time.sleep(max(0.0, (switch - clock.now()).total_seconds() / clock.acceleration) + 0.02)
    after = meter.read_voltage_v()
    taken_after = emulators["X"].readings[-1][0]
    assert taken_before < switch < taken_after
    assert before == pytest.approx(0.0, abs=6 * NOISE_V)
    assert after == pytest.approx(0.095, abs=6 * NOISE_V)


def test_two_meters_share_one_adapter_and_trigger_together(world, clock, gpib_lab):
    prologix, emulators, meters = gpib_lab
    world.set_current("X", 0.95)
    world.set_current("Z", -0.5)
    meters["X"].configure_dcv(0.1, nplc=1)
    meters["Z"].configure_dcv(1, nplc=1)
    assert meters["Z"].read_voltage_v() == pytest.approx(-0.5, abs=6 * NOISE_V)
    assert meters["X"].read_voltage_v() == pytest.approx(0.095, abs=6 * NOISE_V)
    # One GET to both meters: readings at (nearly) the same simulated instant.
    meters["X"].transport.adapter.trigger(22, 23)
    x, z = meters["X"].fetch_voltage_v(), meters["Z"].fetch_voltage_v()
    assert (x, z) == (pytest.approx(0.095, abs=6 * NOISE_V), pytest.approx(-0.5, abs=6 * NOISE_V))
    (tx, _), (tz, _) = emulators["X"].readings[-1], emulators["Z"].readings[-1]
    assert abs(tz - tx) < timedelta(seconds=1)  # a few ms of wall time at 200x
    addresses = [line for line in prologix.received if line.startswith(b"++addr")]
    assert addresses[:2] == [b"++addr 22\n", b"++addr 23\n"]


def test_external_trigger_reading(world, gpib_lab):
    _, emulators, meters = gpib_lab
    world.set_current("X", 0.2)
    meter = meters["X"]
    meter.configure_dcv(0.1, nplc=1)
    meter.trigger_event = "EXT"
    emulators["X"].external_trigger()
    assert meter.fetch_voltage_v() == pytest.approx(0.02, abs=6 * NOISE_V)


def test_3458a_error_register(gpib_lab):
    _, _, meters = gpib_lab
    meter = meters["X"]
    meter.write("BOGUS 1")
    assert meter.next_error() == (16, "UNKNOWN COMMAND RECEIVED")
    meter.write("NPLC 5000")
    meter.write("TRIG SOMETIMES")
    assert meter.next_error() == (96, "UNKNOWN PARAMETER RECEIVED; PARAMETER OUT OF RANGE")
    assert meter.next_error() == (0, "NO ERROR")


def test_3458a_overload(world, gpib_lab):
    _, _, meters = gpib_lab
    world.set_current("X", 1.5)  # 0.15 V on the 0.1 V range (120 % is 0.12 V)
    meters["X"].configure_dcv(0.1, nplc=1)
    with pytest.raises(InputOverload, match="3458A X: input overload"):
        meters["X"].read_voltage_v()
    meters["X"].configure_dcv(1, nplc=1)
    assert meters["X"].read_voltage_v() == pytest.approx(0.15, abs=6 * NOISE_V)


def test_without_end_always_the_controller_waits_for_eoi(gpib_lab):
    _, _, meters = gpib_lab
    meter = meters["X"]
    meter.write("PRESET NORM")  # END OFF: answers come without EOI
    started = time.monotonic()
    assert meter.id == "HP3458A"  # the bytes still arrive ...
    meter.write("END ALWAYS")
    assert meter.id == "HP3458A"
    # ... but the controller held the bus for its read timeout (150 ms) after the first.
    assert time.monotonic() - started >= 0.15


def test_data_bytes_survive_the_escaping(gpib_lab):
    prologix, _, meters = gpib_lab
    meters["X"].transport.write(b'DISP MSG,"I=+0.95 A\r\nOK"\n')
    deadline = time.monotonic() + 1.0
    while not prologix.bus and time.monotonic() < deadline:
        time.sleep(0.005)
    assert prologix.bus[-1] == (22, b'DISP MSG,"I=+0.95 A\r\nOK"\n')


def test_an_unescaped_plus_would_be_lost(world, clock):
    """Why the driver escapes: the controller drops an unescaped '+' from data."""
    heard: list[bytes] = []

    class Listener(GpibDevice):
        def listen(self, message: bytes) -> None:
            heard.append(message)

    prologix = PrologixEmulator({5: Listener("listener")})
    prologix.start()
    port = SerialTransport(prologix.port)
    try:
        port.write(b"++eos 2\n++addr 5\nNPLC +1\nNPLC \x1b+1\n")
        deadline = time.monotonic() + 1.0
        while len(heard) < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        port.close()
        prologix.stop()
    assert heard == [b"NPLC 1\n", b"NPLC +1\n"]


# -- faults behind the Prologix ---------------------------------------------------------------
def test_silent_3458a_times_out_then_recovers(world, gpib_lab):
    _, emulators, meters = gpib_lab
    world.set_current("X", 0.95)
    meters["X"].configure_dcv(0.1, nplc=1)
    emulators["X"].fault = "no_response"
    with pytest.raises(InstrumentTimeout, match=r"3458A X: no reading after 'TRIG SGL'"):
        meters["X"].read_voltage_v()
    emulators["X"].fault = None
    time.sleep(0.2)  # the controller's own wait (150 ms) ends
    assert meters["X"].read_voltage_v() == pytest.approx(0.095, abs=6 * NOISE_V)


def test_garbage_from_the_3458a_is_malformed(gpib_lab):
    _, emulators, meters = gpib_lab
    meters["X"].configure_dcv(0.1, nplc=1)
    emulators["X"].fault = "garbage"
    with pytest.raises(MalformedResponse, match=r"xfe#\?E\+"):
        meters["X"].read_voltage_v()


def test_hung_adapter_times_out(gpib_lab):
    prologix, _, meters = gpib_lab
    meters["X"].configure_dcv(0.1, nplc=1)
    prologix.fault = "no_response"
    with pytest.raises(InstrumentTimeout, match=r"3458A X: no reading after 'TRIG SGL'"):
        meters["X"].read_voltage_v()


def unplug(emulator) -> str:
    """Inject ``"disconnect"`` and wait until the emulator has pulled the cable; the old port."""
    old_port = emulator.port
    emulator.fault = "disconnect"
    deadline = time.monotonic() + 1.0
    while emulator.port == old_port and time.monotonic() < deadline:
        time.sleep(0.005)
    assert emulator.port != old_port
    return old_port


def test_unplugged_adapter_is_an_io_error_then_plugs_in_on_a_new_port(world, gpib_lab):
    prologix, _, meters = gpib_lab
    world.set_current("X", 0.95)
    unplug(prologix)
    with pytest.raises(InstrumentError, match=r"write to /dev/pts/\d+ failed") as info:
        meters["X"].configure_dcv(0.1)
    assert not isinstance(info.value, InstrumentTimeout)
    prologix.fault = None  # plugged in again: a new port, factory settings
    adapter = PrologixAdapter(SerialTransport(prologix.port), read_timeout_ms=150, timeout=1.0)
    meter = HP3458A(PrologixGpib(adapter, 22), name="3458A X", timeout=0.3)
    try:
        meter.configure_dcv(0.1, nplc=1)
        assert meter.read_voltage_v() == pytest.approx(0.095, abs=6 * NOISE_V)
    finally:
        meter.close()


def test_reading_from_an_unplugged_adapter_is_an_io_error(gpib_lab):
    prologix, _, meters = gpib_lab
    unplug(prologix)
    with pytest.raises(InstrumentError) as info:
        meters["X"].read_voltage_v()  # begins with clear_input
    assert not isinstance(info.value, InstrumentTimeout)


# -- 34401A on RS-232 ------------------------------------------------------------------------
def test_34401a_measures_the_coil_current_through_the_shunt(world, serial_lab):
    emulator, dmm = serial_lab
    world.set_current("Y", -0.95)
    dmm.configure_dcv(1, nplc=10)
    assert dmm.id == "HEWLETT-PACKARD,34401A,0,11-5-2"
    assert (emulator.remote, emulator.trigger_source, emulator.range) == (True, "BUS", 1.0)
    ammeter = ShuntAmmeter(dmm, 1.0, 1e-6, name="shunt Y")
    currents = [ammeter.current_a for _ in range(10)]
    assert_readings_follow_the_world(world, emulator, "Y", currents, NOISE_V)
    assert statistics.fmean(currents) == pytest.approx(-0.95, abs=5 * NOISE_V / 10**0.5)
    assert dmm.next_error() == (0, "No error")


def test_34401a_answers_end_in_cr_lf(serial_lab):
    emulator, _ = serial_lab
    port = SerialTransport(emulator.port, exclusive=False)
    try:
        port.write(b"SYST:ERR?\n")
        assert port.read_line(1.0) == b'+0,"No error"\r\n'
        port.write(b"SYST:REM\nCONF:VOLT:DC 10,DEF\nREAD?\n")  # trigger source IMM after CONF
        assert re.fullmatch(rb"[+-]\d\.\d{8}E[+-]\d{2}\r\n", port.read_line(1.0))
    finally:
        port.close()


def test_34401a_in_local_mode_refuses_readings(serial_lab):
    _, dmm = serial_lab
    with pytest.raises(InstrumentTimeout, match=r"no response to 'FETC\?'"):
        dmm.read_voltage_v()  # SYST:REM was never sent
    assert dmm.next_error() == (550, "Command not allowed in local")


def test_34401a_error_queue(serial_lab):
    _, dmm = serial_lab
    dmm.configure_dcv(1, nplc=1)
    dmm.write("BOGUS 1")
    dmm.write("READ?")  # with trigger source BUS
    dmm.write("*TRG")  # not waiting for a trigger
    assert dmm.next_error() == (-113, "Undefined header")
    assert dmm.next_error() == (-214, "Trigger deadlock")
    assert dmm.next_error() == (-211, "Trigger ignored")
    assert dmm.next_error() == (0, "No error")


def test_34401a_external_trigger(world, serial_lab):
    emulator, dmm = serial_lab
    world.set_current("Y", 0.3)
    dmm.configure_dcv(1, nplc=1)
    dmm.trigger_source = "EXT"
    dmm.arm()
    deadline = time.monotonic() + 1.0
    while not emulator.waiting and time.monotonic() < deadline:
        time.sleep(0.005)
    emulator.external_trigger()
    assert dmm.fetch_voltage_v() == pytest.approx(0.3, abs=6 * NOISE_V)


def test_34401a_overload(world, serial_lab):
    _, dmm = serial_lab
    world.set_current("Y", 0.13)  # 0.13 V on the 0.1 V range
    dmm.configure_dcv(0.1, nplc=1)
    with pytest.raises(InputOverload):
        dmm.read_voltage_v()


def test_34401a_no_response_times_out(serial_lab):
    emulator, dmm = serial_lab
    dmm.configure_dcv(1, nplc=0.02)
    emulator.fault = "no_response"
    with pytest.raises(InstrumentTimeout, match=r"34401A Y: no response to 'FETC\?'"):
        dmm.read_voltage_v()


def test_34401a_garbage_is_malformed(serial_lab):
    emulator, dmm = serial_lab
    dmm.configure_dcv(1, nplc=0.02)
    emulator.fault = "garbage"
    with pytest.raises(MalformedResponse, match=r"34401A Y: malformed reading b'\\xfe#\?E\+"):
        dmm.read_voltage_v()


def test_34401a_disconnect_is_an_io_error_then_plugs_in_on_a_new_port(world, serial_lab):
    emulator, dmm = serial_lab
    world.set_current("Y", 0.5)
    dmm.configure_dcv(1, nplc=0.02)
    unplug(emulator)
    with pytest.raises(InstrumentError, match=r"write to /dev/pts/\d+ failed") as info:
        dmm.read_voltage_v()  # begins with the INIT write
    assert not isinstance(info.value, InstrumentTimeout)
    emulator.fault = None
    again = Agilent34401A(SerialTransport(emulator.port), name="34401A Y", timeout=0.25)
    try:  # the meter kept its settings: remote, 1 V range, trigger source BUS
        assert again.read_voltage_v() == pytest.approx(0.5, abs=6 * NOISE_V)
    finally:
        again.close()


@pytest.mark.parametrize(
    ("resistance_ohm", "u_resistance_ohm", "message"),
    [
        (0.0, 1e-6, "resistance_ohm must be > 0"),
        (-0.1, 1e-6, "resistance_ohm must be > 0"),
        (float("nan"), 1e-6, "resistance_ohm must be > 0"),
        (0.1, -1e-6, "u_resistance_ohm must be ≥ 0"),
        (0.1, float("inf"), "u_resistance_ohm must be ≥ 0"),
    ],
)
def test_shunt_values_are_checked(serial_lab, resistance_ohm, u_resistance_ohm, message):
    _, dmm = serial_lab
    with pytest.raises(ValueError, match=f"shunt Y: {message}"):
        ShuntAmmeter(dmm, resistance_ohm, u_resistance_ohm, name="shunt Y")


def test_unknown_faults(gpib_lab, serial_lab):
    prologix, emulators, _ = gpib_lab
    emulator, _ = serial_lab
    for device in (prologix, emulators["X"], emulator):
        with pytest.raises(ValueError, match="unknown fault 'melted'"):
            device.fault = "melted"


@pytest.mark.parametrize(
    ("header", "short"),
    [
        ("CONFigure:VOLTage:DC", "CONF:VOLT:DC"),
        ("conf:volt", "CONF:VOLT:DC"),
        (":INITiate:IMMediate", "INIT"),
        ("SENSe:VOLTage:DC:NPLCycles?", "VOLT:DC:NPLC?"),
        ("SYSTem:ERRor?", "SYST:ERR?"),
        ("*trg", "*TRG"),
    ],
)
def test_scpi_headers(header, short):
    assert scpi_header(header) == short
