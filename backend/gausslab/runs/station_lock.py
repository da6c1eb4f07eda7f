"""One acquisition per station at a time, and a way to tell that it is still alive.

The acquiring process holds an exclusive ``flock`` on the station's lock file for as long
as it drives the instruments. The kernel releases the lock when that process ends, however
it ends (SIGKILL included), so "the lock is free but a run is still marked running" means
the run's worker died: the station guard then makes the coils safe and resumes the run.
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path
from types import TracebackType
from typing import Self

from gausslab.settings import get_settings

# Lock files this process has open. A child forked while one is held (Celery's pool
# replacing a dead process while the guard checks the station) would inherit a copy of the
# descriptor, and with it the flock, for its whole life: the child closes its copies at once.
_held_fds: set[int] = set()


def _close_inherited_locks() -> None:
    for fd in _held_fds:
        try:
            os.close(fd)
        except OSError:
            pass
    _held_fds.clear()


os.register_at_fork(after_in_child=_close_inherited_locks)


def lock_path(station: str) -> Path:
    return get_settings().data_dir / "locks" / f"station-{station}.lock"


def unsafe_marker(station: str) -> Path:
    """Present while the station's coils could not be confirmed de-energised; the guard
    keeps trying the safe state until it succeeds, then removes it."""
    return lock_path(station).with_suffix(".unsafe")


class StationLock:
    """``with StationLock(name, timeout=…) as held:`` — ``held`` is False if it timed out.

    ``timeout=0`` tries once (the guard's check); the file is opened per instance, so two
    instances exclude each other even inside one process.
    """

    def __init__(self, station: str, *, timeout: float = 0.0) -> None:
        self.path = lock_path(station)
        self.timeout = timeout
        self._fd: int | None = None
        self.held = False

    def __enter__(self) -> Self:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        _held_fds.add(self._fd)
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                self.held = True
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    break
                time.sleep(0.05)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._fd is not None:
            _held_fds.discard(self._fd)
            os.close(self._fd)  # closing releases the flock
            self._fd = None
        self.held = False
