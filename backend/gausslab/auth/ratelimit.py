"""Login throttling: too many failed logins for one email or from one address → 429.

Failures are counted in a fixed window per key (``email:<address>``, ``client:<host>``); a key
with ``MAX_FAILURES`` failures is refused until its window ends. The counters live in Redis when
the broker is Redis (shared by every API process) and in this process otherwise (the embedded
demo, one process).
"""

import threading
import time
from functools import lru_cache
from typing import Protocol

import redis

from gausslab.settings import get_settings

MAX_FAILURES = 5
WINDOW_SECONDS = 5 * 60


class LoginLimiter(Protocol):
    def retry_after(self, keys: list[str]) -> int:
        """Seconds until the most blocked of ``keys`` may try again; 0 if none is blocked."""

    def fail(self, keys: list[str]) -> None:
        """Count one failed login against each key."""

    def clear(self, key: str) -> None:
        """Forget the failures of ``key`` (after a successful login)."""


class MemoryLimiter:
    """Counters in this process (the embedded demo runs one API process)."""

    def __init__(self, max_failures: int = MAX_FAILURES, window_s: int = WINDOW_SECONDS):
        self.max_failures, self.window_s = max_failures, window_s
        self._windows: dict[str, tuple[float, int]] = {}  # key → (window end, failures)
        self._lock = threading.Lock()

    def _current(self, key: str, now: float) -> tuple[float, int]:
        end, count = self._windows.get(key, (0.0, 0))
        if end <= now:
            self._windows.pop(key, None)
            return now + self.window_s, 0
        return end, count

    def retry_after(self, keys: list[str]) -> int:
        now = time.monotonic()
        with self._lock:
            waits = [end - now for end, count in (self._current(k, now) for k in keys)
                     if count >= self.max_failures]
        return max(1, round(max(waits))) if waits else 0

    def fail(self, keys: list[str]) -> None:
        now = time.monotonic()
        with self._lock:
            for key in keys:
                end, count = self._current(key, now)
                self._windows[key] = (end, count + 1)

    def clear(self, key: str) -> None:
        with self._lock:
            self._windows.pop(key, None)


class RedisLimiter:
    """Counters in Redis, shared by every API process: ``INCR`` + ``EXPIRE`` on the first."""

    PREFIX = "gausslab:login-failures:"

    def __init__(self, url: str, max_failures: int = MAX_FAILURES,
                 window_s: int = WINDOW_SECONDS):
        self.redis = redis.Redis.from_url(url)
        self.max_failures, self.window_s = max_failures, window_s

    def retry_after(self, keys: list[str]) -> int:
        pipe = self.redis.pipeline()
        for key in keys:
            pipe.get(self.PREFIX + key)
            pipe.ttl(self.PREFIX + key)
        replies = pipe.execute()
        waits = [max(1, ttl) for count, ttl in zip(replies[::2], replies[1::2], strict=True)
                 if count is not None and int(count) >= self.max_failures]
        return max(waits) if waits else 0

    def fail(self, keys: list[str]) -> None:
        pipe = self.redis.pipeline()
        for key in keys:
            pipe.incr(self.PREFIX + key)
            pipe.expire(self.PREFIX + key, self.window_s, nx=True)
        pipe.execute()

    def clear(self, key: str) -> None:
        self.redis.delete(self.PREFIX + key)


@lru_cache
def get_login_limiter() -> LoginLimiter:
    """The limiter of this process: Redis when the broker is Redis, else in memory."""
    url = get_settings().broker_url
    if url.startswith(("redis://", "rediss://")):
        return RedisLimiter(url)
    return MemoryLimiter()
