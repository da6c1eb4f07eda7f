"""Station clocks: real time, or accelerated simulated time for the virtual lab.

Every timestamp a station produces comes from its clock, in UTC. An
:class:`AcceleratedClock` is fully defined by three numbers written into the
station descriptor, so the virtual lab and a station worker in another
process compute the same simulated time from the shared system wall clock::

    sim_time = epoch_sim + (time.time() - epoch_wall) * acceleration
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from datetime import UTC, datetime, timedelta
from typing import Any, Protocol


class Clock(Protocol):
    """Where a station gets the time from."""

    #: simulated seconds per wall second (1 for real hardware); convert
    #: station-time durations into wall-clock timeouts with it.
    acceleration: float

    def now(self) -> datetime:
        """Return the current station time (timezone-aware UTC)."""
        ...

    def sleep(self, seconds: float) -> None:
        """Sleep for ``seconds`` of station time."""
        ...


class RealClock:
    """The computer's UTC clock."""

    acceleration = 1.0

    def now(self) -> datetime:
        return datetime.now(UTC)

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


class AcceleratedClock:
    """Simulated UTC time running ``acceleration`` times faster than the wall clock.

    Parameters
    ----------
    epoch_wall : Unix time (``time.time()``, s) at which simulated time was ``epoch_sim``.
    epoch_sim : simulated UTC instant at ``epoch_wall``.
    acceleration : simulated seconds per wall second (> 0).
    """

    def __init__(self, epoch_wall: float, epoch_sim: datetime, acceleration: float) -> None:
        if not acceleration > 0:
            raise ValueError(f"acceleration must be > 0, got {acceleration!r}")
        if epoch_sim.tzinfo is None:
            raise ValueError("epoch_sim must be timezone-aware (UTC)")
        self.epoch_wall = float(epoch_wall)
        self.epoch_sim = epoch_sim.astimezone(UTC)
        self.acceleration = float(acceleration)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AcceleratedClock:
        """Build from a descriptor's ``clock`` section (``epoch_sim`` as ISO 8601)."""
        try:
            epoch_sim = datetime.fromisoformat(str(data["epoch_sim"]))
            return cls(float(data["epoch_wall"]), epoch_sim, float(data["acceleration"]))
        except KeyError as exc:
            raise ValueError(f"clock descriptor lacks {exc.args[0]!r}: {dict(data)!r}") from exc

    def to_dict(self) -> dict[str, Any]:
        """The descriptor ``clock`` section; ``from_dict(to_dict())`` gives the same clock."""
        return {
            "epoch_wall": self.epoch_wall,
            "epoch_sim": self.epoch_sim.isoformat(timespec="microseconds").replace("+00:00", "Z"),
            "acceleration": self.acceleration,
        }

    def at_wall(self, wall: float) -> datetime:
        """Return the simulated UTC time at Unix wall time ``wall`` (s)."""
        return self.epoch_sim + timedelta(seconds=(wall - self.epoch_wall) * self.acceleration)

    def now(self) -> datetime:
        return self.at_wall(time.time())

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self.acceleration)


def sleep_until(clock: Clock, instant: datetime) -> None:
    """Sleep until station time ``instant`` (returns at once if it has passed).

    Step schedules should sleep until absolute instants rather than for
    durations, so that command latencies do not accumulate over a sequence.
    """
    clock.sleep((instant - clock.now()).total_seconds())
