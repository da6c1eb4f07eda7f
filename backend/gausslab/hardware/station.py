"""A station: the instruments wired to one lab PC, opened from a JSON descriptor.

Descriptor (written by the virtual lab, or by hand for real hardware)::

    {
      "name": "sim",
      "clock": {"epoch_wall": 1772326800.0, "epoch_sim": "2026-03-01T01:00:00.000000Z",
                "acceleration": 200.0},
      "magnetometer": {"driver": "gsm19", "port": "/dev/pts/7", "baudrate": 9600,
                       "cycle_s": 3.0},
      "current_sources": {
        "X": {"driver": "scpi", "port": "/dev/pts/8", "baudrate": 9600,
              "max_current_a": 2.0, "timeout_s": 3.0},
        "Y": {...}, "Z": {...}
      }
    }

``clock`` omitted or ``{"kind": "real"}`` means the computer's UTC clock.
Optional keys: ``baudrate`` (9600), ``cycle_s`` (3.0), ``timeout_s`` (3.0 wall seconds per answer).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from gausslab.hardware.clock import AcceleratedClock, Clock, RealClock
from gausslab.hardware.current_source import ScpiCurrentSource
from gausslab.hardware.gsm19 import GSM19
from gausslab.hardware.transport import SerialTransport

log = logging.getLogger(__name__)

AXES = ("X", "Y", "Z")


def _clock_from(section: Mapping[str, Any] | None) -> Clock:
    if section is None or section.get("kind") == "real":
        return RealClock()
    return AcceleratedClock.from_dict(section)


def _require(section: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in section:
        raise ValueError(f"station descriptor: {where} lacks {key!r}")
    return section[key]


def _check_driver(section: Mapping[str, Any], expected: str, where: str) -> None:
    driver = _require(section, "driver", where)
    if driver != expected:
        raise ValueError(
            f"station descriptor: {where} driver {driver!r} unknown (use {expected!r})"
        )


@dataclass
class Station:
    """The instruments of one lab PC.

    Leaving the ``with`` block puts every source in its safe state (0 A,
    output off) and closes the ports, whatever happened inside.
    """

    name: str
    clock: Clock
    magnetometer: GSM19
    current_sources: dict[str, ScpiCurrentSource] = field(default_factory=dict)

    @classmethod
    def from_descriptor(cls, descriptor: str | PathLike[str] | Mapping[str, Any]) -> Station:
        """Open the drivers named in a descriptor (a dict or a JSON file path)."""
        if isinstance(descriptor, Mapping):
            data: Mapping[str, Any] = descriptor
        else:
            data = json.loads(Path(descriptor).read_text())
        clock = _clock_from(data.get("clock"))

        mag = _require(data, "magnetometer", "station")
        _check_driver(mag, "gsm19", "magnetometer")
        sources = _require(data, "current_sources", "station")
        for axis, section in sources.items():
            if axis not in AXES:
                raise ValueError(f"station descriptor: unknown coil axis {axis!r} (use {AXES})")
            _check_driver(section, "scpi", f"current source {axis}")
            _require(section, "max_current_a", f"current source {axis}")

        opened: list[SerialTransport] = []
        try:
            transport = SerialTransport(
                _require(mag, "port", "magnetometer"), mag.get("baudrate", 9600)
            )
            opened.append(transport)
            magnetometer = GSM19(transport, clock, cycle_s=float(mag.get("cycle_s", 3.0)))
            drivers: dict[str, ScpiCurrentSource] = {}
            for axis, section in sources.items():
                transport = SerialTransport(
                    _require(section, "port", f"current source {axis}"),
                    section.get("baudrate", 9600),
                )
                opened.append(transport)
                drivers[axis] = ScpiCurrentSource(
                    transport,
                    max_current_a=float(section["max_current_a"]),
                    name=f"current source {axis}",
                    timeout=float(section.get("timeout_s", 3.0)),
                )
        except BaseException:
            for transport in opened:
                transport.close()
            raise
        return cls(str(data.get("name", "station")), clock, magnetometer, drivers)

    def safe_state(self) -> bool:
        """Set every source to 0 A with output off; never raises. True if all confirmed."""
        results = [source.safe_state() for source in self.current_sources.values()]
        return all(results)

    def close(self) -> None:
        """Close every port; never raises."""
        self.magnetometer.close()
        for source in self.current_sources.values():
            source.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if not self.safe_state():
                log.error("station %s: safe state not confirmed for every source", self.name)
        finally:
            self.close()
