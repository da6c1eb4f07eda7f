"""The emulated fluxgate (device under test): bytes, rate, readings vs its model, faults."""

from __future__ import annotations

import itertools
import re
import time
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.errors import InstrumentError, InstrumentTimeout, MalformedResponse
from gausslab.hardware.fluxgate import Fluxgate, parse_line
from gausslab.hardware.transport import SerialTransport
from gausslab.science.magnetometer import (
    axis_angles_deg,
    calibrate_in_coil_system,
    olsen_angles_deg,
)
from gausslab.sim.fluxgate import FluxgateEmulator, format_line
from gausslab.sim.world import AXES, World

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)
ACCELERATION = 20.0  # 10 samples/s -> 200 lines per wall second


@pytest.fixture
def world() -> World:
    return World(seed=7, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)


@pytest.fixture
def clock() -> AcceleratedClock:
    return AcceleratedClock(time.time(), EPOCH_SIM, ACCELERATION)


@pytest.fixture
def emulator(world, clock):
    emulator = FluxgateEmulator(world, clock, seed=11)
    emulator.start()
    yield emulator
    emulator.stop()


@pytest.fixture
def fluxgate(emulator, clock):
    fluxgate = Fluxgate(SerialTransport(emulator.port), clock)
    yield fluxgate
    fluxgate.close()


def sent_at(emulator: FluxgateEmulator, line: bytes) -> datetime:
    """Simulated time at which the emulator sent ``line``."""
    history = list(emulator.history)  # a snapshot: the emulator thread appends
    return next(t for t, sent in reversed(history) if sent == line)


def readings_after(fluxgate: Fluxgate, emulator: FluxgateEmulator, t: datetime, n: int):
    """The next ``n`` readings with their send times, of samples taken after ``t``."""
    fluxgate.flush()
    taken = []
    while len(taken) < n:
        reading = fluxgate.read_reading()
        sent = sent_at(emulator, format_line(reading.field_nt, reading.overload))
        if sent > t:  # not a line computed before the change and still in flight
            taken.append((sent, reading))
    return taken


def test_format_line_is_the_documented_one():
    assert format_line([18812.344, -15.2, 45390.551], [False] * 3) == (
        b"+018812.34 -000015.20 +045390.55\r\n"
    )
    assert format_line([100000.0, -0.001, -100000.0], [True, False, True]) == (
        b"+100000.00* -000000.00 -100000.00*\r\n"
    )


def test_lines_on_the_port_and_the_sample_grid(emulator):
    port = SerialTransport(emulator.port)
    try:
        port.read_line(1.0, b"\r\n")  # may be a tail: the port opened mid-stream
        lines = [port.read_line(1.0, b"\r\n") for _ in range(5)]
    finally:
        port.close()
    for line in lines:
        assert re.fullmatch(rb"[+-]\d{6}\.\d{2} [+-]\d{6}\.\d{2} [+-]\d{6}\.\d{2}\r\n", line), line
    times = [sent_at(emulator, line) for line in lines]
    assert {b - a for a, b in itertools.pairwise(times)} == {timedelta(milliseconds=100)}


def test_axes_are_parameterised_as_the_calibration_expects(emulator):
    axes = emulator.axes
    assert_allclose(np.linalg.norm(axes, axis=1), 1.0, rtol=1e-14)
    # Olsen angles do not depend on the mounting rotation: they are the chosen ones.
    assert_allclose(olsen_angles_deg(axes=axes), emulator.delta_deg, atol=1e-12)
    assert_allclose(axis_angles_deg(axes=axes), [90.02, 90.035, 89.985], atol=2e-4)
    # The mounting tilts U (x̂ of the sensor frame) off coil x by the y, z rotation.
    tilt = np.degrees(np.arccos(axes[0] @ [1.0, 0.0, 0.0]))
    assert tilt == pytest.approx(np.hypot(0.10, 0.25), abs=1e-6)  # small-angle


def test_readings_follow_the_device_model(world, clock, emulator, fluxgate):
    world.set_current("X", 0.5, at=clock.now())
    world.set_current("Z", -0.3, at=clock.now())
    taken = readings_after(fluxgate, emulator, clock.now(), 40)
    readings = [reading for _, reading in taken]
    residuals = []
    for t, reading in taken:
        expected = emulator.expected_output_nt(world.field_vector_nt(t))
        residuals.append(np.asarray(reading.field_nt) - expected)
        assert not reading.overloaded
    residuals = np.array(residuals)
    # noise 0.05 nT, quantisation 0.005 nT: 6σ per sample, 5σ/√n for the mean
    assert np.max(np.abs(residuals)) < 0.31
    assert_allclose(residuals.mean(axis=0), 0.0, atol=5 * 0.05 / np.sqrt(len(readings)))
    # The raw outputs differ from the field by the device's imperfections, far beyond noise.
    field = world.field_vector_nt(readings[-1].time)
    assert np.max(np.abs(np.asarray(readings[-1].field_nt) - field)) > 20.0


def test_a_coil_calibration_recovers_the_device_parameters(world, emulator):
    # Noise-free outputs at the thesis's 7-excitation pattern (Table 24 style).
    currents = np.array(
        [[0, 0, 0], [0.5, 0, 0], [-0.5, 0, 0], [0, 0.5, 0], [0, -0.5, 0], [0, 0, 0.5], [0, 0, -0.5]]
    )
    t = EPOCH_SIM
    readings = [
        emulator.expected_output_nt(world.field_vector_nt(t, dict(zip(AXES, i)))) for i in currents
    ]
    ambient = np.full(len(currents), np.linalg.norm(world.ambient_nt(t)))
    result = calibrate_in_coil_system(
        reading_nt=readings,
        current_a=currents,
        coil_constants_nt_per_a=[world.constants_nt_per_a[a] for a in AXES],
        coil_angles_deg=[
            world.axis_angle_deg(a, b) for a, b in (("X", "Y"), ("X", "Z"), ("Y", "Z"))
        ],
        ambient_nt=ambient,
        offset_nt=emulator.offset_nt,
    )
    assert_allclose(result.sensitivity, emulator.sensitivity, rtol=1e-9)
    assert_allclose(result.axes, emulator.axes, atol=1e-9)
    assert_allclose(result.delta_deg, emulator.delta_deg, atol=1e-7)


def test_an_axis_beyond_range_is_clipped_and_flagged(world, clock, emulator, fluxgate):
    world.set_current("Z", 1.5, at=clock.now())  # Bz ≈ 45 390 + 74 772 nT > 100 µT
    [(_, reading)] = readings_after(fluxgate, emulator, clock.now(), 1)
    assert reading.overload == (False, False, True)
    assert reading.field_nt[2] == 100000.0
    assert abs(reading.field_nt[0]) < 100000.0


def test_silent_and_garbage_faults(emulator, fluxgate):
    fluxgate.read_reading()
    emulator.fault = "silent"
    time.sleep(0.02)
    fluxgate.flush()
    with pytest.raises(InstrumentTimeout, match=r"no sample within 0\.1 s \(received b''\)"):
        fluxgate.read_reading(timeout=0.1)
    emulator.fault = "garbage"
    fluxgate.flush()
    with pytest.raises(MalformedResponse, match=r"\+01#812\.34"):
        for _ in range(2):  # the first bad line after a flush is dropped as a possible tail
            fluxgate.read_reading()
    emulator.fault = None
    fluxgate.flush()
    fluxgate.read_reading()
    assert parse_line(emulator.history[-1][1])


def test_frozen_fault_repeats_the_last_line_and_the_driver_notices(emulator, fluxgate):
    fluxgate.read_reading()
    emulator.fault = "frozen"
    fluxgate.flush()
    with pytest.raises(InstrumentError, match=r"fluxgate output frozen: .* 10 times in a row"):
        for _ in range(12):
            fluxgate.read_reading()
    assert len({line for _, line in list(emulator.history)[-5:]}) == 1


def test_disconnect_fault_pulls_the_cable_and_a_new_port_appears(emulator, clock, fluxgate):
    old_port = emulator.port
    fluxgate.read_reading()
    emulator.fault = "disconnect"
    deadline = time.monotonic() + 2
    while emulator.port == old_port and time.monotonic() < deadline:
        time.sleep(0.005)
    with pytest.raises(InstrumentError, match=f"read from {old_port} failed") as info:
        for _ in range(100):  # lines still buffered in the driver come first
            fluxgate.read_reading(timeout=0.5)
    assert not isinstance(info.value, InstrumentTimeout)
    emulator.fault = None
    replugged = Fluxgate(SerialTransport(emulator.port), clock)
    try:
        assert emulator.port != old_port
        assert not replugged.read_reading().overloaded
    finally:
        replugged.close()
