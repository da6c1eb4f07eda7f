"""An accelerated zero/+I/−I coil-constant sequence through the real drivers.

At 200x with 20 s steps one repetition (60 s simulated) takes 0.3 s of wall
time. The drivers must keep up: every reading arrives, on the 3 s grid,
shortly after it was taken, and shows the field of the current in effect at
its timestamp.

A wall-clock stall of the test process (a loaded CI machine) is 200x longer
in simulated time, so the assertions hold whatever the scheduling: readings
are judged against the simulated instants the current was switched (even a
whole step late under load), lags by their median.
"""

from __future__ import annotations

import itertools
import statistics
import time
from dataclasses import dataclass
from datetime import datetime, timedelta

import pytest

from gausslab.hardware.gsm19 import Reading
from gausslab.hardware.station import Station
from gausslab.sim.lab import VirtualLab

STEP_S = 20.0
CYCLE_S = 3.0
FIELD_NT = {0.0: 49_133.0, 0.95: 77_634.7, -0.95: 51_995.6}  # the model, ±30 nT of drift


@dataclass
class Step:
    current_a: float
    commanded: datetime  #: station time just before the set command
    confirmed: datetime  #: station time once the source confirmed it


@dataclass
class Sample:
    step: int
    reading: Reading
    lag_s: float  #: station time at receipt minus the reading's time


def run_sequence(
    station: Station, currents: list[float], axis: str = "X"
) -> tuple[list[Step], list[Sample]]:
    """Set each current for STEP_S of station time; collect every reading."""
    clock, mag, source = station.clock, station.magnetometer, station.current_sources[axis]
    source.output_enabled = True
    mag.flush()
    start = clock.now()
    steps: list[Step] = []
    samples: list[Sample] = []
    reading, lag = None, 0.0
    for index, current in enumerate(currents):
        commanded = clock.now()
        source.current_setpoint_a = current
        steps.append(Step(current, commanded, clock.now()))
        end = start + timedelta(seconds=STEP_S * (index + 1))
        while True:
            if reading is None:
                reading = mag.read_reading()
                lag = (clock.now() - reading.time).total_seconds()
            if reading.time >= end:
                break  # the first reading of the next step
            if reading.time >= start:  # not one from before the sequence
                samples.append(Sample(index, reading, lag))
            reading = None
    source.safe_state()
    return steps, samples


def check(steps: list[Step], samples: list[Sample], lab: VirtualLab) -> None:
    times = [s.reading.time for s in samples]
    gaps = {b - a for a, b in itertools.pairwise(times)}
    assert gaps == {timedelta(seconds=CYCLE_S)}, "a gap or a repeated reading"
    assert abs(len(samples) - len(steps) * STEP_S / CYCLE_S) <= 2
    assert lab.magnetometer.dropped == 0
    lags = [s.lag_s for s in samples]
    assert min(lags) >= 0  # never a reading from the future
    # No backlog: typically a fraction of a cycle; the bound leaves room for a loaded machine.
    assert statistics.median(lags) < 5 * CYCLE_S
    # Every reading shows the current in effect at its own timestamp.
    checked = 0
    for s in samples:
        current = current_in_effect(steps, s.reading.time)
        if current is not None:
            assert s.reading.field_nt == pytest.approx(FIELD_NT[current], abs=30), s
            checked += 1
    assert checked >= 0.75 * len(samples)


def current_in_effect(steps: list[Step], t: datetime) -> float | None:
    """The commanded current at station time ``t``; None during a command's round trip."""
    current = 0.0
    for step in steps:
        if t < step.commanded:
            break
        if t <= step.confirmed:
            return None
        current = step.current_a
    return current


def timed_sequence(repetitions: int) -> tuple[float, list[Step], list[Sample], VirtualLab]:
    with VirtualLab(seed=3, acceleration=200) as lab, lab.open_station() as station:
        started = time.perf_counter()
        steps, samples = run_sequence(station, [0.0, 0.95, -0.95] * repetitions)
        wall = time.perf_counter() - started
    return wall, steps, samples, lab


def test_three_repetitions_at_200x():
    wall, steps, samples, lab = timed_sequence(3)  # 180 s simulated
    check(steps, samples, lab)
    assert 0.85 < wall < 2.0


@pytest.mark.slow
def test_twenty_repetitions_at_200x(capsys):
    wall, steps, samples, lab = timed_sequence(20)  # 1200 s simulated
    check(steps, samples, lab)
    assert 5.9 < wall < 8.0
    lags = sorted(s.lag_s for s in samples)
    with capsys.disabled():
        print(
            f"\n20 repetitions (1200 s sim) at 200x: {wall:.2f} s wall, {len(samples)} readings,"
            f" lag median {statistics.median(lags):.2f} s sim, max {lags[-1]:.2f} s sim"
        )
