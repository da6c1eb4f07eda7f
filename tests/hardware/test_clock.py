"""Station clocks: the accelerated clock is fully defined by its descriptor."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from datetime import UTC, datetime, timedelta

import pytest

from gausslab.hardware.clock import AcceleratedClock, RealClock, sleep_until

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)


def test_sim_time_follows_the_defining_formula():
    clock = AcceleratedClock(1_000_000.0, EPOCH_SIM, 200)
    assert clock.at_wall(1_000_000.0) == EPOCH_SIM
    assert clock.at_wall(1_000_001.5) == EPOCH_SIM + timedelta(seconds=300)
    assert clock.at_wall(999_999.0) == EPOCH_SIM - timedelta(seconds=200)


def test_descriptor_round_trip_gives_the_same_clock():
    clock = AcceleratedClock(time.time(), datetime(2026, 3, 1, 1, 0, 0, 123456, tzinfo=UTC), 200)
    section = json.loads(json.dumps(clock.to_dict()))
    assert section["epoch_sim"] == "2026-03-01T01:00:00.123456Z"
    twin = AcceleratedClock.from_dict(section)
    for wall in (clock.epoch_wall, clock.epoch_wall + 0.123457, clock.epoch_wall + 86400.5):
        assert twin.at_wall(wall) == clock.at_wall(wall)


def test_a_clock_in_another_process_agrees():
    clock = AcceleratedClock(time.time(), EPOCH_SIM, 200)
    script = (
        "import json, sys, time\n"
        "from gausslab.hardware.clock import AcceleratedClock\n"
        "clock = AcceleratedClock.from_dict(json.loads(sys.argv[1]))\n"
        "before = time.time(); now = clock.now(); after = time.time()\n"
        "print(json.dumps([before, now.isoformat(), after]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, json.dumps(clock.to_dict())],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    ).stdout
    before, now, after = json.loads(out)
    assert clock.at_wall(before) <= datetime.fromisoformat(now) <= clock.at_wall(after)


def test_sleep_scales_by_the_acceleration():
    clock = AcceleratedClock(time.time(), EPOCH_SIM, 200)
    start_sim, start_wall = clock.now(), time.monotonic()
    clock.sleep(20)  # 20 s simulated = 0.1 s wall
    wall = time.monotonic() - start_wall
    assert 0.095 <= wall < 0.5
    assert clock.now() - start_sim >= timedelta(seconds=19.9)


def test_sleep_until_an_instant():
    clock = AcceleratedClock(time.time(), EPOCH_SIM, 200)
    target = clock.now() + timedelta(seconds=10)
    sleep_until(clock, target)
    assert clock.now() >= target - timedelta(seconds=0.2)
    started = time.monotonic()
    sleep_until(clock, target - timedelta(hours=1))  # in the past: returns at once
    assert time.monotonic() - started < 0.01


def test_real_clock_is_utc():
    now = RealClock().now()
    assert now.tzinfo is not None and now.utcoffset() == timedelta(0)
    assert abs((now - datetime.now(UTC)).total_seconds()) < 1
    assert RealClock.acceleration == 1.0


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"epoch_wall": 0, "epoch_sim": "2026-03-01T00:00:00Z", "acceleration": 0}, "acceleration"),
        ({"epoch_wall": 0, "epoch_sim": "2026-03-01T00:00:00", "acceleration": 2}, "timezone"),
        ({"epoch_sim": "2026-03-01T00:00:00Z", "acceleration": 2}, "epoch_wall"),
    ],
)
def test_bad_clock_sections(section, message):
    with pytest.raises(ValueError, match=message):
        AcceleratedClock.from_dict(section)
