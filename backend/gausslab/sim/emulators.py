"""Instrument emulators speaking the real bytes on pseudo-terminals.

Each emulator owns the master end of a pty and runs in its own thread; the
drivers open the slave end (``port``, e.g. ``/dev/pts/7``) with pyserial,
exactly as they would open a real serial port. The byte formats are those
documented in :mod:`gausslab.hardware.gsm19` and
:mod:`gausslab.hardware.current_source`.

Faults for tests (``emulator.fault = ...``, or ``VirtualLab.inject_fault``):

- magnetometer: ``"silent"`` (stops sending), ``"garbage"`` (sends
  unparseable lines), ``"low_quality"`` (quality number 20), ``"frozen"``
  (repeats its last line for ever), ``"disconnect"`` (the port vanishes like an
  unplugged USB adapter: the driver's reads and writes fail; clearing the fault
  plugs the instrument in again on a *new* ``port``, the driver must reopen);
- current source: ``"no_response"`` (ignores every command, like a pulled
  cable), ``"garbage"`` (answers every query with junk), ``"runaway"`` (a failed
  regulator: from the next setpoint on, the output overshoots it by 20 %).
"""

from __future__ import annotations

import fcntl
import logging
import math
import os
import select
import struct
import termios
import threading
import tty
from collections import deque
from datetime import datetime, timedelta

from gausslab.hardware.clock import AcceleratedClock
from gausslab.sim.world import World

log = logging.getLogger(__name__)

# Readings nobody collects are dropped once this much is queued (a pty holds
# about 4 KB in its line discipline), as on a serial line with no listener.
# At 200x with a 3 s cycle that is 2 s of wall time without reading.
_MAX_QUEUED_BYTES = 3072


class PtyPort:
    """A pseudo-terminal pair: the emulator uses the master, drivers open ``port``."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        # Raw mode before any driver opens the port: no echo of our own
        # output back to us, no line editing, CR/LF passed through unchanged.
        tty.setraw(self._slave, termios.TCSANOW)
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self._slave)
        self._tail = b""  # the unwritten end of a partly written message

    def queued(self) -> int:
        """Bytes sent to the slave side and not yet read by the driver."""
        raw = fcntl.ioctl(self._slave, termios.FIONREAD, b"\0\0\0\0")
        return struct.unpack("i", raw)[0]

    def send(self, data: bytes) -> bool:
        """Queue ``data`` whole, or drop it if the driver is not reading; True if queued.

        A message is never torn: the rest of a partial write goes out first next time.
        """
        self._write_tail()
        if self._tail or self.queued() + len(data) > _MAX_QUEUED_BYTES:
            return False
        self._tail = data
        self._write_tail()
        return True

    def _write_tail(self) -> None:
        while self._tail:
            try:
                written = os.write(self.master, self._tail)
            except BlockingIOError:
                return
            self._tail = self._tail[written:]

    def receive(self, timeout: float) -> bytes:
        """Bytes the driver wrote, waiting at most ``timeout`` s (b"" if none)."""
        ready, _, _ = select.select([self.master], [], [], timeout)
        if not ready:
            return b""
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class Faultable:
    """A device tests can make misbehave: ``device.fault = "silent"``; None is normal.

    Subclasses list their faults in ``faults`` and have a ``name`` for messages.
    """

    faults: tuple[str, ...] = ()
    name: str
    _fault: str | None = None

    @property
    def fault(self) -> str | None:
        """The injected fault, or None for normal operation."""
        return self._fault

    @fault.setter
    def fault(self, fault: str | None) -> None:
        if fault is not None and fault not in self.faults:
            raise ValueError(f"{self.name}: unknown fault {fault!r} (use one of {self.faults})")
        self._fault = fault


class _Emulator(Faultable):
    """A device thread on a pty."""

    faults: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        self.name = name
        self.pty = PtyPort()
        self._fault: str | None = None
        self._unplugged = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run_logged, name=name, daemon=True)

    @property
    def port(self) -> str:
        return self.pty.port

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.pty.close()

    def _run_logged(self) -> None:
        try:
            self._run()
        except Exception:
            log.exception("%s emulator crashed", self.name)

    def _run(self) -> None:
        raise NotImplementedError

    def _plugged(self) -> bool:
        """Handle the ``"disconnect"`` fault (call from the emulator's thread); False while
        the cable is out.

        Pulling the cable closes the pty, so the driver's open port fails with EIO on every
        read and write, as an unplugged USB serial adapter; a new pty is opened first, so it
        never gets the old one's name, and clearing the fault plugs the instrument in again
        on the new ``port``, which the driver must reopen. Swapping in the thread itself
        means no other thread ever waits on a closed descriptor the OS may reuse.
        """
        if self.fault == "disconnect":
            if not self._unplugged:
                old, self.pty = self.pty, PtyPort()
                old.close()
                self._unplugged = True
                self._on_unplug()
            return False
        self._unplugged = False
        return True

    def _on_unplug(self) -> None:
        """What pulling the cable does to the instrument (default: nothing)."""


#: GSM-19 emulator modes, as for the driver
GSM19_MODES = ("continuous", "triggered")


class GSM19Emulator(_Emulator):
    """GSM-19 in continuous mode (one line per ``cycle_s`` of simulated time) or triggered.

    Continuous readings are taken on a grid aligned to whole tenths of a
    second, stamped with the simulated UTC time from ``clock``. In triggered
    mode each ``b"T\\r\\n"`` is answered with one reading taken at the
    trigger's simulated time (truncated to the tenth of a second the line
    shows); other lines are ignored.
    """

    faults = ("silent", "garbage", "low_quality", "frozen", "disconnect")

    def __init__(
        self,
        world: World,
        clock: AcceleratedClock,
        *,
        cycle_s: float = 3.0,
        mode: str = "continuous",
    ) -> None:
        tenths = round(cycle_s * 10)
        if tenths < 1 or not math.isclose(tenths, cycle_s * 10):
            raise ValueError(f"cycle_s must be a multiple of 0.1 s, got {cycle_s!r}")
        if mode not in GSM19_MODES:
            raise ValueError(f"mode must be one of {GSM19_MODES}, got {mode!r}")
        super().__init__("magnetometer")
        self.world = world
        self.clock = clock
        self.cycle = timedelta(milliseconds=100 * tenths)
        self.mode = mode
        self.sent = 0  #: lines written
        self.dropped = 0  #: lines dropped because nobody was reading
        self.triggers = 0  #: triggers received (triggered mode)
        self._last_line: bytes | None = None

    def line(self, t: datetime) -> bytes:
        """Take the reading at ``t`` and format it (exact bytes, CR LF)."""
        field_nt, quality = self.world.measure_total_field(t)
        if self.fault == "garbage":
            return b"19#5\x0012.3 4853?.17 X9\r\n"
        if self.fault == "low_quality":
            quality = min(quality, 20)
        text = f"{t:%H%M%S}.{t.microsecond // 100_000} {field_nt:08.2f} {quality:02d}\r\n"
        return text.encode("ascii")

    def _reading_line(self, t: datetime) -> bytes:
        """The line to send for a reading at ``t`` (the last one again when frozen)."""
        if self.fault == "frozen" and self._last_line is not None:
            return self._last_line
        self._last_line = self.line(t)
        return self._last_line

    def _send(self, line: bytes) -> None:
        if self.pty.send(line):
            self.sent += 1
        else:
            self.dropped += 1

    def _run(self) -> None:
        if self.mode == "triggered":
            self._run_triggered()
        else:
            self._run_continuous()

    def _run_continuous(self) -> None:
        now = self.clock.now()
        # First tick: the next whole tenth of a second.
        tick = now.replace(microsecond=0) + timedelta(
            microseconds=-(-now.microsecond // 100_000) * 100_000
        )
        while not self._stop.is_set():
            if not self._plugged():
                self._stop.wait(0.02)
                continue
            wall_lag_s = (self.clock.now() - tick).total_seconds() / self.clock.acceleration
            if wall_lag_s < 0:
                self._stop.wait(-wall_lag_s)
                continue
            # A thread delayed by the scheduler catches up: the world answers
            # for the tick's time, so late readings are still right. Only
            # after a real suspension (a second or more) are cycles skipped.
            if wall_lag_s > 1.0:
                tick += int((self.clock.now() - tick) / self.cycle) * self.cycle
            line = self._reading_line(tick)
            if self.fault != "silent":
                self._send(line)
            tick += self.cycle

    def _run_triggered(self) -> None:
        pending = b""
        while not self._stop.is_set():
            if not self._plugged():
                pending = b""
                self._stop.wait(0.02)
                continue
            pending += self.pty.receive(timeout=0.02)
            *lines, pending = pending.split(b"\n")
            for line in lines:
                if line.strip() != b"T":
                    continue
                now = self.clock.now()
                self.triggers += 1
                t = now.replace(microsecond=now.microsecond // 100_000 * 100_000)
                reply = self._reading_line(t)
                if self.fault != "silent":
                    self._send(reply)


def format_number(value: float) -> str:
    """SCPI number format of the emulated source, e.g. ``+9.50012E-01``."""
    return f"{value:+.5E}"


class ScpiCurrentSourceEmulator(_Emulator):
    """SCPI current source feeding coil ``axis`` of the world.

    Parameters
    ----------
    world : the physics model whose coil current this source sets.
    clock : stamps each current change with simulated time.
    axis : "X", "Y" or "Z".
    compliance_a : hardware limit in A; larger setpoints give error -222.
    gain_error : relative error of the output current (true = set·(1+gain)+offset).
    offset_a : output offset in A.
    """

    faults = ("no_response", "garbage", "runaway")
    #: a failed regulator under the "runaway" fault: the output overshoots by this factor
    RUNAWAY_GAIN = 1.2

    def __init__(
        self,
        world: World,
        clock: AcceleratedClock,
        axis: str,
        *,
        compliance_a: float = 2.2,
        gain_error: float = 30e-6,
        offset_a: float = 4e-6,
    ) -> None:
        super().__init__(f"current_source {axis}")
        self.world = world
        self.clock = clock
        self.axis = axis
        self.compliance_a = compliance_a
        self.gain_error = gain_error
        self.offset_a = offset_a
        self.idn = f"GAUSSLAB,VCS-2A,SIM-{axis},0.1.0"
        self.setpoint_a = 0.0
        self.output_on = False
        self.errors: deque[str] = deque(maxlen=16)
        self.received: deque[bytes] = deque(maxlen=1000)  #: last command lines received

    def _apply(self) -> None:
        gain = 1 + self.gain_error
        if self.fault == "runaway" and self.setpoint_a != 0.0:
            gain *= self.RUNAWAY_GAIN
        actual = self.setpoint_a * gain + self.offset_a if self.output_on else 0.0
        self.world.set_current(self.axis, actual, at=self.clock.now())

    def handle(self, line: bytes) -> bytes | None:
        """Execute one command line (without LF); return the response bytes or None."""
        text = line.decode("ascii", "replace").strip()
        header, _, argument = text.partition(" ")
        header, argument = header.upper(), argument.strip()
        response: str | None = None
        if header == "*IDN?":
            response = self.idn
        elif header == "SOUR:CURR?":
            response = format_number(self.setpoint_a)
        elif header == "SOUR:CURR":
            try:
                value = float(argument)
            except ValueError:
                self.errors.append('-104,"Data type error"')
            else:
                if not math.isfinite(value) or abs(value) > self.compliance_a:
                    self.errors.append('-222,"Data out of range"')
                else:
                    self.setpoint_a = value
                    self._apply()
        elif header == "OUTP" and argument.upper() in ("ON", "1", "OFF", "0"):
            self.output_on = argument.upper() in ("ON", "1")
            self._apply()
        elif header == "OUTP":
            self.errors.append('-104,"Data type error"')
        elif header == "OUTP?":
            response = "1" if self.output_on else "0"
        elif header == "MEAS:CURR?":
            response = format_number(self.world.sample_current_a(self.axis))
        elif header == "SYST:ERR?":
            response = self.errors.popleft() if self.errors else '0,"No error"'
        else:
            self.errors.append('-113,"Undefined header"')
        if response is None:
            return None
        if self.fault == "garbage":
            return b"\xfe#?E+\n"
        return response.encode("ascii") + b"\n"

    def _run(self) -> None:
        pending = b""
        while not self._stop.is_set():
            pending += self.pty.receive(timeout=0.05)
            *lines, pending = pending.split(b"\n")
            for line in lines:
                if self.fault == "no_response":
                    continue
                self.received.append(line + b"\n")
                response = self.handle(line)
                if response is not None:
                    self.pty.send(response)
