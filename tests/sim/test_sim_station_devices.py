"""A station on a virtual lab with Modbus sources, shunt ammeters and a fluxgate under test."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import datetime

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.hardware.agilent34401a import Agilent34401A
from gausslab.hardware.errors import InstrumentRejected, MalformedResponse
from gausslab.hardware.fluxgate import FluxgateReading
from gausslab.hardware.hp3458a import HP3458A
from gausslab.hardware.modbus_current_source import ModbusCurrentSource
from gausslab.hardware.station import Station
from gausslab.hardware.transport import SerialTransport
from gausslab.sim.fluxgate import format_line
from gausslab.sim.lab import GPIB_ADDRESSES, SHUNT_OHM, U_SHUNT_OHM, VirtualLab
from gausslab.sim.world import World
from tests.sim.conftest import EPOCH_SIM

#: a 1 Ω shunt read with 0.5 µV noise: the current to a few µA
CURRENT_TOLERANCE_A = 3e-6


def quiet_world() -> World:
    return World(seed=4, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)


@pytest.fixture
def modbus_lab() -> Iterator[VirtualLab]:
    """Modbus sources with their watchdog, 34401A ammeters and a fluxgate under test."""
    lab = VirtualLab(
        world=quiet_world(),
        acceleration=200,
        epoch_sim=EPOCH_SIM,
        current_sources="modbus",
        ammeters="34401a",
        fluxgate=True,
    )
    with lab:
        yield lab


def sample_after(
    lab: VirtualLab, station: Station, t: datetime
) -> tuple[FluxgateReading, datetime]:
    """The first fluxgate sample taken at or after ``t``, and the simulated time it was taken."""
    assert lab.fluxgate is not None and station.fluxgate is not None
    station.fluxgate.flush()
    for _ in range(1000):
        reading = station.fluxgate.read_reading()
        line = format_line(reading.field_nt, reading.overload)
        tick = next(tick for tick, sent in reversed(lab.fluxgate.history) if sent == line)
        if tick >= t:
            return reading, tick
    raise AssertionError(f"no fluxgate sample after {t}")


def test_descriptor_names_the_modbus_sources_ammeters_and_fluxgate(modbus_lab):
    descriptor = modbus_lab.descriptor
    x = descriptor["current_sources"]["X"]
    assert x == {
        "driver": "modbus",
        "host": "127.0.0.1",
        "port": modbus_lab.current_sources["X"].port,
        "device_id": 1,
        "max_current_a": 2.0,
        "watchdog_s": 2.0,
    }
    assert descriptor["ammeters"]["Y"] == {
        "voltmeter": {"driver": "34401a", "port": modbus_lab.ammeters["Y"].port, "baudrate": 9600},
        "shunt_ohm": SHUNT_OHM,
        "u_shunt_ohm": U_SHUNT_OHM,
    }
    assert descriptor["fluxgate"]["port"] == modbus_lab.fluxgate.port
    assert descriptor["magnetometer"]["mode"] == "continuous"


def test_currents_over_the_shunts_and_the_fluxgate_follow_the_world(modbus_lab):
    lab, world = modbus_lab, modbus_lab.world
    with lab.open_station() as station:
        assert all(isinstance(s, ModbusCurrentSource) for s in station.current_sources.values())
        assert all(isinstance(a.voltmeter, Agilent34401A) for a in station.ammeters.values())
        x = station.current_sources["X"]
        assert x.heartbeat_running
        assert lab.current_sources["X"].watchdog_ms == 2000  # armed by the station
        at_zero, _ = sample_after(lab, station, lab.clock.now())

        x.output_enabled = True
        x.current_setpoint_a = 0.95
        switched = lab.clock.now()
        measured = station.measure_current_a("X")
        t, volts = lab.ammeters["X"].readings[-1]
        true_a = world.current_a("X", t)
        # The source's gain error (30 ppm) is visible over the shunt: the true current, not
        # the setpoint, to within the meter's noise.
        assert true_a - 0.95 == pytest.approx(0.95 * 30e-6 + 4e-6, rel=1e-3)
        assert measured == pytest.approx(true_a, abs=CURRENT_TOLERANCE_A)
        assert measured == pytest.approx(volts / SHUNT_OHM, abs=1e-8)
        for axis in ("Y", "Z"):  # the other ammeters read their own, unpowered coils
            assert station.measure_current_a(axis) == pytest.approx(0.0, abs=CURRENT_TOLERANCE_A)

        energised, tick = sample_after(lab, station, switched)
        assert world.current_a("X", tick) == true_a
        expected = lab.fluxgate.expected_output_nt(world.field_vector_nt(tick))
        assert_allclose(energised.field_nt, expected, atol=0.5)  # noise 0.05 nT
        # The step is the coil's field seen through the sensor's axes and scale factors.
        step_nt = np.subtract(energised.field_nt, at_zero.field_nt)
        coil_nt = world.coil_field_nt({"X": true_a, "Y": 0.0, "Z": 0.0})
        assert_allclose(step_nt, lab.fluxgate.sensitivity * (lab.fluxgate.axes @ coil_nt), atol=0.5)
        assert np.linalg.norm(step_nt) > 40_000
    for axis, source in lab.current_sources.items():
        assert (source.setpoint_a, source.output_on, source.trips) == (0.0, False, 0), axis
    # X was zeroed before its output went off (Modbus FC16 then FC05)
    assert list(lab.current_sources["X"].writes)[-2:] == [(16, 0, [0, 0]), (5, 0, [False])]
    assert world.current_a("X") == 0.0
    assert not x.heartbeat_running


def test_faults_reach_the_new_devices(modbus_lab):
    lab = modbus_lab
    with lab.open_station() as station:
        lab.inject_fault("ammeter Y", "garbage")
        with pytest.raises(MalformedResponse, match="34401A Y"):
            station.measure_current_a("Y")
        lab.clear_fault("ammeter Y")
        assert station.measure_current_a("Y") == pytest.approx(0.0, abs=CURRENT_TOLERANCE_A)

        lab.inject_fault("current_source Z", "exception")
        with pytest.raises(InstrumentRejected, match="06 SLAVE DEVICE BUSY"):
            station.current_sources["Z"].current_setpoint_a = 0.1
        lab.clear_fault("current_source Z")

        lab.inject_fault("fluxgate", "garbage")
        assert lab.fluxgate.fault == "garbage"
        lab.clear_fault("fluxgate")
        assert lab.fluxgate.fault is None
    with pytest.raises(ValueError, match=r"unknown device 'prologix' \(use one of .*'ammeter X'"):
        lab.inject_fault("prologix", "no_response")  # this lab has 34401As, no GPIB
    with pytest.raises(ValueError, match="'fluxgate', 'ambient'"):
        lab.inject_fault("ammeter W", "garbage")
    with pytest.raises(ValueError, match="unknown fault 'melted'"):
        lab.inject_fault("ammeter X", "melted")


def test_3458as_behind_one_prologix_each_measure_their_own_coil():
    lab = VirtualLab(world=quiet_world(), acceleration=200, epoch_sim=EPOCH_SIM, ammeters="3458a")
    with lab:
        descriptor = lab.descriptor
        for axis, address in GPIB_ADDRESSES.items():
            assert descriptor["ammeters"][axis]["voltmeter"] == {
                "driver": "3458a",
                "port": lab.prologix.port,
                "gpib_address": address,
            }
        with lab.open_station() as station:
            meters = [station.ammeters[axis].voltmeter for axis in ("X", "Y", "Z")]
            assert all(isinstance(m, HP3458A) for m in meters)
            assert len({id(m.transport.adapter) for m in meters}) == 1  # one shared controller
            currents = {"X": 0.95, "Y": -0.6, "Z": 0.0}
            for axis, current in currents.items():
                source = station.current_sources[axis]
                source.output_enabled = True
                source.current_setpoint_a = current
            for axis in ("Z", "X", "Y"):
                measured = station.measure_current_a(axis)
                t, volts = lab.ammeters[axis].readings[-1]
                assert measured == pytest.approx(volts / SHUNT_OHM, abs=1e-8)
                assert measured == pytest.approx(lab.world.current_a(axis, t), abs=3e-6)
                assert measured == pytest.approx(currents[axis], abs=1e-4)
            assert {address for address, _ in lab.prologix.bus} == set(GPIB_ADDRESSES.values())
            lab.inject_fault("prologix", "no_response")
            lab.clear_fault("prologix")
        # Leaving the station closed the controller's port (and every other).
        SerialTransport(lab.prologix.port).close()
        assert all(not source.output_on for source in lab.current_sources.values())
