"""The virtual lab: a world and its emulated instruments, described for a station.

In a test::

    with VirtualLab(seed=1, acceleration=200) as lab:
        with Station.from_descriptor(lab.descriptor) as station:
            station.current_sources["X"].current_setpoint_a = 0.95
            ...

By default the lab has a GSM-19 and three SCPI current sources on ptys. Options
add what a real station may have: Modbus TCP current sources with their
communication watchdog, shunt ammeters read by 34401A meters or by 3458A meters
behind one Prologix GPIB controller, a fluxgate under test, and the physics of a
coil system of the thesis (``preset="ptb"``, ``"niemegk"``, ``"pruhonice"``)::

    VirtualLab(preset="ptb", current_sources="modbus", ammeters="3458a", fluxgate=True)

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
from gausslab.sim.emulators import GSM19_MODES, GSM19Emulator, ScpiCurrentSourceEmulator
from gausslab.sim.fluxgate import FluxgateEmulator
from gausslab.sim.modbus_source import ModbusCurrentSourceEmulator
from gausslab.sim.presets import PRESETS, CoilSystemPreset, get_preset, world_for
from gausslab.sim.voltmeters import Agilent34401AEmulator, HP3458AEmulator, PrologixEmulator
from gausslab.sim.world import AXES, World

#: fault targets accepted by :meth:`VirtualLab.inject_fault`
AMBIENT_FAULTS = ("disturbance",)
DISTURBANCE_NT = 50.0
#: kinds of current source and of ammeter a lab can have
CURRENT_SOURCE_KINDS = ("scpi", "modbus")
AMMETER_KINDS = ("34401a", "3458a")
#: the shunt each emulated ammeter measures over (true value = certified value), in Ω,
#: and the standard uncertainty of its certified value
SHUNT_OHM = 1.0
U_SHUNT_OHM = 10e-6
#: GPIB addresses of the 3458As, all behind one Prologix controller
GPIB_ADDRESSES = {"X": 22, "Y": 23, "Z": 24}
#: wall seconds without a request after which a Modbus source drops its output
MODBUS_WATCHDOG_S = 2.0
#: default software current limit without a preset, A
MAX_CURRENT_A = 2.0

CurrentSourceEmulator = ScpiCurrentSourceEmulator | ModbusCurrentSourceEmulator
AmmeterEmulator = Agilent34401AEmulator | HP3458AEmulator

#: the emulated fluxgate's sample rate, Hz of simulated time: a few samples per GSM-19
#: cycle, without spending a CPU core on lines nobody reads at 200x acceleration
FLUXGATE_RATE_HZ = 1.0


def _device_seed(world_seed: int, device: int) -> int:
    """A noise seed for emulated device number ``device``, independent of the world's streams."""
    return int(np.random.SeedSequence([world_seed, device]).generate_state(1)[0])


class VirtualLab:
    """Emulated instruments on ptys and 127.0.0.1, driven by a :class:`World`.

    Parameters
    ----------
    seed : seeds the world (ignored when ``world`` is given) and the devices' noise.
    acceleration : simulated seconds per wall second.
    epoch_sim : simulated UTC time at start (default: the real time now).
    magnetometer_cycle_s : GSM-19 cycle in simulated seconds (multiple of 0.1).
    magnetometer_mode : ``"continuous"`` (the GSM-19 streams) or ``"triggered"``.
    world : a configured physics model (default ``World(seed=seed)``).
    preset : a coil system of the thesis, ``"ptb"``, ``"niemegk"`` or ``"pruhonice"``:
        the world is ``presets.world_for(preset, seed=seed)`` (not with ``world``).
    max_current_a : software limit written into the descriptor for each source
        (default: the preset's, else 2 A).
    compliance_a : hardware limit of each emulated source.
    current_sources : ``"scpi"`` (serial, on ptys) or ``"modbus"`` (Modbus TCP on
        127.0.0.1, one server per axis, the watchdog set to ``MODBUS_WATCHDOG_S``).
    ammeters : None, ``"34401a"`` (one meter per axis, each on its pty) or
        ``"3458a"`` (at GPIB ``GPIB_ADDRESSES`` behind one Prologix controller),
        each measuring its axis's current over a ``SHUNT_OHM`` shunt.
    fluxgate : whether a fluxgate under test streams its samples on a pty.
    name : station name in the descriptor.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        acceleration: float = 200.0,
        epoch_sim: datetime | None = None,
        magnetometer_cycle_s: float = 3.0,
        magnetometer_mode: str = "continuous",
        world: World | None = None,
        preset: str | None = None,
        max_current_a: float | None = None,
        compliance_a: float = 2.2,
        current_sources: str = "scpi",
        ammeters: str | None = None,
        fluxgate: bool = False,
        name: str = "sim",
    ) -> None:
        if current_sources not in CURRENT_SOURCE_KINDS:
            raise ValueError(
                f"current_sources must be one of {CURRENT_SOURCE_KINDS}, got {current_sources!r}"
            )
        if ammeters is not None and ammeters not in AMMETER_KINDS:
            raise ValueError(f"ammeters must be None or one of {AMMETER_KINDS}, got {ammeters!r}")
        if magnetometer_mode not in GSM19_MODES:
            raise ValueError(
                f"magnetometer_mode must be one of {GSM19_MODES}, got {magnetometer_mode!r}"
            )
        if world is not None and preset is not None:
            raise ValueError("give either world or preset, not both")
        #: the coil system modelled, if a preset was named
        self.preset: CoilSystemPreset | None = None
        if preset is not None:
            self.preset = get_preset(preset)
            world = world_for(preset, seed=seed)
        self.world = world if world is not None else World(seed=seed)
        self.acceleration = acceleration
        self.epoch_sim = epoch_sim
        self.magnetometer_cycle_s = magnetometer_cycle_s
        self.magnetometer_mode = magnetometer_mode
        if max_current_a is None:
            max_current_a = self.preset.max_current_a if self.preset else MAX_CURRENT_A
        self.max_current_a = max_current_a
        self.compliance_a = compliance_a
        self.current_source_kind = current_sources
        self.ammeter_kind = ammeters
        self.with_fluxgate = fluxgate
        self.name = name
        self.clock: AcceleratedClock | None = None
        self.magnetometer: GSM19Emulator | None = None
        self.current_sources: dict[str, CurrentSourceEmulator] = {}
        self.ammeters: dict[str, AmmeterEmulator] = {}
        #: the GPIB controller of the 3458As (``ammeters="3458a"``)
        self.prologix: PrologixEmulator | None = None
        self.fluxgate: FluxgateEmulator | None = None

    # -- life cycle -------------------------------------------------------------
    def start(self) -> Self:
        """Open the ptys and sockets and start the emulator threads."""
        if self.clock is not None:
            raise RuntimeError("virtual lab already started")
        world = self.world
        clock = self.clock = AcceleratedClock(
            time.time(), self.epoch_sim or datetime.now(UTC), self.acceleration
        )
        self.magnetometer = GSM19Emulator(
            world, clock, cycle_s=self.magnetometer_cycle_s, mode=self.magnetometer_mode
        )
        source = (
            ModbusCurrentSourceEmulator
            if self.current_source_kind == "modbus"
            else ScpiCurrentSourceEmulator
        )
        self.current_sources = {
            axis: source(world, clock, axis, compliance_a=self.compliance_a) for axis in AXES
        }
        if self.ammeter_kind is not None:
            meter = Agilent34401AEmulator if self.ammeter_kind == "34401a" else HP3458AEmulator
            self.ammeters = {
                axis: meter(
                    world, clock, axis, shunt_ohm=SHUNT_OHM, seed=_device_seed(world.seed, k)
                )
                for k, axis in enumerate(AXES, start=1)
            }
        if self.ammeter_kind == "3458a":
            self.prologix = PrologixEmulator(
                {GPIB_ADDRESSES[axis]: meter for axis, meter in self.ammeters.items()}
            )
        if self.with_fluxgate:
            self.fluxgate = FluxgateEmulator(
                world, clock, rate_hz=FLUXGATE_RATE_HZ, seed=_device_seed(world.seed, len(AXES) + 1)
            )
        try:
            for emulator in self._emulators():
                emulator.start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop the threads and close the ptys and sockets (open drivers then get errors)."""
        for emulator in self._emulators():
            emulator.stop()

    def _emulators(self) -> list[Any]:
        """Every emulator with a thread of its own (the 3458As live in the Prologix's)."""
        threaded = [
            self.magnetometer,
            *self.current_sources.values(),
            *(m for m in self.ammeters.values() if isinstance(m, Agilent34401AEmulator)),
            self.prologix,
            self.fluxgate,
        ]
        return [e for e in threaded if e is not None]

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
        """The station descriptor of what runs (see :mod:`gausslab.hardware.station`)."""
        if self.clock is None or self.magnetometer is None:
            raise RuntimeError("start the virtual lab first")
        descriptor: dict[str, Any] = {
            "name": self.name,
            "clock": self.clock.to_dict(),
            "magnetometer": {
                "driver": "gsm19",
                "port": self.magnetometer.port,
                "baudrate": 9600,
                "cycle_s": self.magnetometer_cycle_s,
                "mode": self.magnetometer_mode,
            },
            "current_sources": {
                axis: self._source_descriptor(source)
                for axis, source in self.current_sources.items()
            },
        }
        if self.ammeters:
            descriptor["ammeters"] = {
                axis: {
                    "voltmeter": self._voltmeter_descriptor(axis, meter),
                    "shunt_ohm": SHUNT_OHM,
                    "u_shunt_ohm": U_SHUNT_OHM,
                }
                for axis, meter in self.ammeters.items()
            }
        if self.fluxgate is not None:
            descriptor["fluxgate"] = {
                "driver": "fluxgate",
                "port": self.fluxgate.port,
                "baudrate": 9600,
                "rate_hz": FLUXGATE_RATE_HZ,
            }
        return descriptor

    def _source_descriptor(self, source: CurrentSourceEmulator) -> dict[str, Any]:
        if isinstance(source, ModbusCurrentSourceEmulator):
            return {
                "driver": "modbus",
                "host": source.host,
                "port": source.port,
                "device_id": source.device_id,
                "max_current_a": self.max_current_a,
                "watchdog_s": MODBUS_WATCHDOG_S,
            }
        return {
            "driver": "scpi",
            "port": source.port,
            "baudrate": 9600,
            "max_current_a": self.max_current_a,
        }

    def _voltmeter_descriptor(self, axis: str, meter: AmmeterEmulator) -> dict[str, Any]:
        if isinstance(meter, HP3458AEmulator):
            assert self.prologix is not None
            return {
                "driver": "3458a",
                "port": self.prologix.port,
                "gpib_address": GPIB_ADDRESSES[axis],
            }
        return {"driver": "34401a", "port": meter.port, "baudrate": 9600}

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

        ``device`` and its faults:

        - ``"magnetometer"``: ``silent``, ``garbage``, ``low_quality``, ``frozen``,
          ``disconnect``;
        - ``"current_source X"`` (also Y, Z): SCPI ``no_response``, ``garbage``;
          Modbus ``exception``, ``no_response``, ``disconnect``;
        - ``"ammeter X"`` (also Y, Z): 34401A ``no_response``, ``garbage``,
          ``disconnect``; 3458A ``no_response``, ``garbage``;
        - ``"prologix"`` (with 3458As): ``no_response``, ``disconnect``;
        - ``"fluxgate"``: ``silent``, ``garbage``, ``frozen``, ``disconnect``;
        - ``"ambient"``: ``disturbance`` (a 50 nT step along the ambient field).

        A ``disconnect`` moves the device to a new port once cleared; the
        :attr:`descriptor` then names it.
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

    def devices(self) -> dict[str, Any]:
        """The emulated devices by the names :meth:`inject_fault` takes (but ``"ambient"``)."""
        named: dict[str, Any] = {}
        if self.magnetometer is not None:
            named["magnetometer"] = self.magnetometer
        named.update({f"current_source {a}": e for a, e in self.current_sources.items()})
        named.update({f"ammeter {a}": e for a, e in self.ammeters.items()})
        if self.prologix is not None:
            named["prologix"] = self.prologix
        if self.fluxgate is not None:
            named["fluxgate"] = self.fluxgate
        return named

    def _device(self, device: str) -> Any:
        named = self.devices()
        if device in named:
            return named[device]
        if not named:
            raise ValueError(f"unknown device {device!r}: start the virtual lab first")
        choices = ", ".join(repr(name) for name in [*named, "ambient"])
        raise ValueError(f"unknown device {device!r} (use one of {choices})")


def run_sim(
    descriptor_path: str | PathLike[str],
    acceleration: float = 200.0,
    seed: int = 0,
    *,
    magnetometer_cycle_s: float = 3.0,
    preset: str | None = None,
    current_sources: str = "scpi",
    ammeters: str | None = None,
    fluxgate: bool = False,
) -> None:
    """Run a virtual lab until SIGINT/SIGTERM, with its descriptor at ``descriptor_path``.

    The keyword options are those of :class:`VirtualLab` (bad ones raise
    ``ValueError`` before anything starts). Prints the descriptor path once the
    instruments are up; removes the file on exit so no worker opens ports that
    no longer exist.
    """
    lab = VirtualLab(
        seed=seed,
        acceleration=acceleration,
        magnetometer_cycle_s=magnetometer_cycle_s,
        preset=preset,
        current_sources=current_sources,
        ammeters=ammeters,
        fluxgate=fluxgate,
    )
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)
    }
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
    parser.add_argument("--preset", choices=sorted(PRESETS), help="coil system of the thesis")
    parser.add_argument("--current-sources", choices=CURRENT_SOURCE_KINDS, default="scpi")
    parser.add_argument("--ammeters", choices=AMMETER_KINDS, help="shunt ammeters (default: none)")
    parser.add_argument("--fluxgate", action="store_true", help="add a fluxgate under test")
    args = parser.parse_args(argv)
    run_sim(
        args.descriptor,
        args.acceleration,
        args.seed,
        magnetometer_cycle_s=args.cycle,
        preset=args.preset,
        current_sources=args.current_sources,
        ammeters=args.ammeters,
        fluxgate=args.fluxgate,
    )


if __name__ == "__main__":
    main()
