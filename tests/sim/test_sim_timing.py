"""An accelerated zero/+I/−I coil-constant sequence through the real drivers.

At 200x with 20 s steps one repetition (60 s simulated) takes 0.3 s of wall
time. The drivers must keep up: every reading arrives, on the 3 s grid,
shortly after it was taken.
"""

from __future__ import annotations

import itertools
import statistics
import time
from dataclasses import dataclass
from datetime import timedelta

import pytest
from gausslab.hardware.gsm19 import Reading
from gausslab.hardware.station import Station
from gausslab.sim.lab import VirtualLab

STEP_S = 20.0
CYCLE_S = 3.0


@dataclass
class Sample:
    step: int
    current_a: float
    reading: Reading
    lag_s: float  #: station time at receipt minus the reading's time


def run_sequence(station: Station, currents: list[float], axis: str = "X") -> list[Sample]:
    """Set each current for STEP_S of station time; collect every reading."""
    clock, mag, source = station.clock, station.magnetometer, station.current_sources[axis]
    source.output_enabled = True
    mag.flush()
    start = clock.now()
    samples: list[Sample] = []
    reading, lag = None, 0.0
    for step, current in enumerate(currents):
        source.current_setpoint_a = current
        end = start + timedelta(seconds=STEP_S * (step + 1))
        while True:
            if reading is None:
                reading = mag.read_reading()
                lag = (clock.now() - reading.time).total_seconds()
            if reading.time >= end:
                break  # the first reading of the next step
            samples.append(Sample(step, current, reading, lag))
            reading = None
    source.safe_state()
    return samples


def check(samples: list[Sample], repetitions: int, lab: VirtualLab) -> None:
    times = [s.reading.time for s in samples]
    assert all(b - a == timedelta(seconds=CYCLE_S) for a, b in itertools.pairwise(times)), (
        "gap or backlog"
    )
    expected_count = repetitions * 3 * STEP_S / CYCLE_S
    assert abs(len(samples) - expected_count) <= 2
    lags = [s.lag_s for s in samples]
    assert min(lags) >= 0  # never a reading from the future
    assert statistics.median(lags) < CYCLE_S
    assert max(lags) < 5 * CYCLE_S
    assert lab.magnetometer.dropped == 0
    # After a one-reading dead band every step shows its commanded field.
    # (The first reading of a step may have been taken before the switch.)
    by_current = {0.0: 49_133.0, 0.95: 77_634.7, -0.95: 51_995.6}
    for previous, s in itertools.pairwise(samples):
        if s.step == previous.step:
            assert s.reading.field_nt == pytest.approx(by_current[s.current_a], abs=30), s


def timed_sequence(repetitions: int) -> tuple[float, list[Sample], VirtualLab]:
    with VirtualLab(seed=3, acceleration=200) as lab, lab.open_station() as station:
        started = time.perf_counter()
        samples = run_sequence(station, [0.0, 0.95, -0.95] * repetitions)
        wall = time.perf_counter() - started
    return wall, samples, lab


def test_three_repetitions_at_200x():
    wall, samples, lab = timed_sequence(3)  # 180 s simulated
    check(samples, 3, lab)
    assert 0.85 < wall < 1.5


@pytest.mark.slow
def test_twenty_repetitions_at_200x(capsys):
    wall, samples, lab = timed_sequence(20)  # 1200 s simulated
    check(samples, 20, lab)
    assert 5.9 < wall < 7.0
    lags = sorted(s.lag_s for s in samples)
    with capsys.disabled():
        print(
            f"\n20 repetitions (1200 s sim) at 200x: {wall:.2f} s wall, {len(samples)} readings,"
            f" lag median {statistics.median(lags):.2f} s sim, max {lags[-1]:.2f} s sim"
        )
