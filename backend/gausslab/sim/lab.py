"""The virtual lab: a world and its emulated instruments, described for a station.

In a test::

    with VirtualLab(seed=1, acceleration=200) as lab:
        with Station.from_descriptor(lab.descriptor) as station:
            station.current_sources["X"].current_setpoint_a = 0.95
            ...

For a worker in another process, write the descriptor to a file and let the
worker open ``Station.from_descriptor(path)``; ``gausslab sim`` does that with
:func:`run_sim` and keeps the lab running until SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import threading
import time
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np

from gausslab.hardware.clock import AcceleratedClock
from gausslab.hardware.station import Station
from gausslab.sim.emulators import GSM19Emulator, ScpiCurrentSourceEmulator
from gausslab.sim.world import AXES, World

#: fault targets accepted by :meth:`VirtualLab.inject_fault`
AMBIENT_FAULTS = ("disturbance",)
DISTURBANCE_NT = 50.0


class VirtualLab:
    """Emulated GSM-19 and three SCPI current sources on ptys, driven by a :class:`World`.

    Parameters
    ----------
    seed : seeds the world (ignored when ``world`` is given).
    acceleration : simulated seconds per wall second.
    epoch_sim : simulated UTC time at start (default: the real time now).
    magnetometer_cycle_s : GSM-19 cycle in simulated seconds (multiple of 0.1).
    world : a configured physics model (default ``World(seed=seed)``).
    max_current_a : software limit written into the descriptor for each source.
    compliance_a : hardware limit of each emulated source.
    name : station name in the descriptor.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        acceleration: float = 200.0,
        epoch_sim: datetime | None = None,
        magnetometer_cycle_s: float = 3.0,
        world: World | None = None,
        max_current_a: float = 2.0,
        compliance_a: float = 2.2,
        name: str = "sim",
    ) -> None:
        self.world = world if world is not None else World(seed=seed)
        self.acceleration = acceleration
        self.epoch_sim = epoch_sim
        self.magnetometer_cycle_s = magnetometer_cycle_s
        self.max_current_a = max_current_a
        self.compliance_a = compliance_a
        self.name = name
        self.clock: AcceleratedClock | None = None
        self.magnetometer: GSM19Emulator | None = None
        self.current_sources: dict[str, ScpiCurrentSourceEmulator] = {}

    # -- life cycle -------------------------------------------------------------
    def start(self) -> Self:
        """Open the ptys and start the emulator threads."""
        if self.clock is not None:
            raise RuntimeError("virtual lab already started")
        self.clock = AcceleratedClock(
            time.time(), self.epoch_sim or datetime.now(UTC), self.acceleration
        )
        self.magnetometer = GSM19Emulator(self.world, self.clock, cycle_s=self.magnetometer_cycle_s)
        self.current_sources = {
            axis: ScpiCurrentSourceEmulator(
                self.world, self.clock, axis, compliance_a=self.compliance_a
            )
            for axis in AXES
        }
        for emulator in self._emulators():
            emulator.start()
        return self

    def stop(self) -> None:
        """Stop the threads and close the ptys (open drivers then get port errors)."""
        for emulator in self._emulators():
            emulator.stop()

    def _emulators(self) -> list[Any]:
        return [e for e in (self.magnetometer, *self.current_sources.values()) if e is not None]

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # -- description ------------------------------------------------------------
    @property
    def descriptor(self) -> dict[str, Any]:
        """The station descriptor (see :mod:`gausslab.hardware.station`)."""
        if self.clock is None or self.magnetometer is None:
            raise RuntimeError("start the virtual lab first")
        return {
            "name": self.name,
            "clock": self.clock.to_dict(),
            "magnetometer": {
                "driver": "gsm19",
                "port": self.magnetometer.port,
                "baudrate": 9600,
                "cycle_s": self.magnetometer_cycle_s,
            },
            "current_sources": {
                axis: {
                    "driver": "scpi",
                    "port": source.port,
                    "baudrate": 9600,
                    "max_current_a": self.max_current_a,
                }
                for axis, source in self.current_sources.items()
            },
        }

    def write_descriptor(self, path: str | PathLike[str]) -> Path:
        """Write the descriptor as JSON, atomically (a worker may be reading it)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(self.descriptor, indent=2) + "\n")
        os.replace(tmp, path)
        return path

    def open_station(self) -> Station:
        """Open a :class:`Station` on this lab's ports (in this process)."""
        return Station.from_descriptor(self.descriptor)

    # -- faults -----------------------------------------------------------------
    def inject_fault(self, device: str, fault: str) -> None:
        """Make a device misbehave until :meth:`clear_fault`.

        ``device``: ``"magnetometer"`` (``silent``, ``garbage``, ``low_quality``),
        ``"current_source X"`` (``no_response``, ``garbage``; also Y, Z), or
        ``"ambient"`` (``disturbance``: a 50 nT step along the ambient field).
        """
        if device == "ambient":
            if fault not in AMBIENT_FAULTS:
                raise ValueError(f"ambient: unknown fault {fault!r} (use one of {AMBIENT_FAULTS})")
            mean = self.world.ambient_mean_nt
            self.world.disturbance_nt = DISTURBANCE_NT * mean / np.linalg.norm(mean)
            return
        self._device(device).fault = fault

    def clear_fault(self, device: str) -> None:
        """Return ``device`` to normal operation."""
        if device == "ambient":
            self.world.disturbance_nt = np.zeros(3)
            return
        self._device(device).fault = None

    def _device(self, device: str) -> GSM19Emulator | ScpiCurrentSourceEmulator:
        if device == "magnetometer" and self.magnetometer is not None:
            return self.magnetometer
        kind, _, axis = device.partition(" ")
        if kind == "current_source" and axis in self.current_sources:
            return self.current_sources[axis]
        raise ValueError(
            f"unknown device {device!r} (use 'magnetometer', 'current_source X|Y|Z', 'ambient';"
            " is the lab started?)"
        )


def run_sim(
    descriptor_path: str | PathLike[str],
    acceleration: float = 200.0,
    seed: int = 0,
    *,
    magnetometer_cycle_s: float = 3.0,
) -> None:
    """Run a virtual lab until SIGINT/SIGTERM, with its descriptor at ``descriptor_path``.

    Prints the descriptor path once the instruments are up; removes the file
    on exit so no worker opens ports that no longer exist.
    """
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)
    }
    lab = VirtualLab(
        seed=seed, acceleration=acceleration, magnetometer_cycle_s=magnetometer_cycle_s
    )
    try:
        with lab:
            path = lab.write_descriptor(descriptor_path)
            print(path, flush=True)
            while not stop.wait(0.5):
                pass
            path.unlink(missing_ok=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(argv: list[str] | None = None) -> None:
    """``gausslab sim`` / ``python -m gausslab.sim.lab``."""
    parser = argparse.ArgumentParser(prog="gausslab sim", description="Run the virtual lab.")
    parser.add_argument(
        "--descriptor", default="var/sim-station.json", help="station descriptor path"
    )
    parser.add_argument("--acceleration", type=float, default=200.0, help="sim s per wall s")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cycle", type=float, default=3.0, help="magnetometer cycle, sim s")
    args = parser.parse_args(argv)
    run_sim(args.descriptor, args.acceleration, args.seed, magnetometer_cycle_s=args.cycle)


if __name__ == "__main__":
    main()
