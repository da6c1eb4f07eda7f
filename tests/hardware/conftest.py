"""A scripted instrument on the master end of a real pseudo-terminal.

The driver under test opens the slave end with pyserial; the peer records
every byte the driver writes and answers each expected command with exact
bytes. Nothing about the serial port is mocked.
"""

from __future__ import annotations

import os
import select
import threading
import tty
from collections.abc import Callable, Iterator
from datetime import UTC, datetime

import pytest


class PtyPeer:
    """Instrument side of a pty: ``script`` is a list of (expected line, reply or None)."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.received = b""
        self.unexpected: list[bytes] = []
        self._script: list[tuple[bytes, bytes | None]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def script(self, *exchanges: tuple[bytes, bytes | None]) -> None:
        """Queue exchanges: on each expected line, send its reply (None: stay silent)."""
        with self._lock:
            self._script.extend(exchanges)

    def send(self, data: bytes) -> None:
        """Send bytes to the driver unprompted (a streaming instrument)."""
        os.write(self.master, data)

    def _run(self) -> None:
        pending = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            with self._lock:
                self.received += data
            pending += data
            while b"\n" in pending:
                line, pending = pending.split(b"\n", 1)
                line += b"\n"
                with self._lock:
                    expected, reply = self._script.pop(0) if self._script else (None, None)
                if line != expected:
                    self.unexpected.append(line)
                elif reply is not None:
                    os.write(self.master, reply)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        os.close(self.master)
        os.close(self._slave)


@pytest.fixture
def make_peer() -> Iterator[Callable[[], PtyPeer]]:
    """Factory of peers, all closed after the test."""
    made: list[PtyPeer] = []

    def make() -> PtyPeer:
        made.append(PtyPeer())
        return made[-1]

    yield make
    for p in made:
        p.close()


@pytest.fixture
def peer(make_peer) -> PtyPeer:
    return make_peer()


class FixedClock:
    """A station clock standing still at ``instant`` (tests set it)."""

    acceleration = 1.0

    def __init__(self, instant: datetime) -> None:
        self.instant = instant

    def now(self) -> datetime:
        return self.instant

    def sleep(self, seconds: float) -> None:
        pass


@pytest.fixture
def fixed_clock() -> FixedClock:
    return FixedClock(datetime(2026, 3, 1, 19, 45, 13, tzinfo=UTC))
