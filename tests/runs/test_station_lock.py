"""The station lock says whether an acquisition is alive, so it must die with its holder and
with nothing else."""

import os
import secrets
import time

from gausslab.runs.station_lock import StationLock


def test_a_process_forked_while_the_lock_is_held_does_not_keep_it():
    station = f"lock-{secrets.token_hex(3)}"
    started, ready = os.pipe()
    with StationLock(station) as held:
        assert held.held
        child = os.fork()
        if child == 0:  # Celery's pool replacing a process while the guard holds the lock
            os.write(ready, b"1")  # running (the fork hooks have run)
            time.sleep(2.0)
            os._exit(0)
        assert os.read(started, 1) == b"1"
    try:
        with StationLock(station) as again:  # the child is still alive
            assert again.held, "the forked child inherited the lock"
    finally:
        os.waitpid(child, 0)


def test_the_lock_excludes_a_second_holder_and_is_free_after_its_holder_dies():
    station = f"lock-{secrets.token_hex(3)}"
    child = os.fork()
    if child == 0:
        with StationLock(station):
            time.sleep(1.0)
        os._exit(0)
    time.sleep(0.3)
    with StationLock(station) as busy:
        assert not busy.held
    os.kill(child, 9)
    os.waitpid(child, 0)
    with StationLock(station) as free:
        assert free.held
