"""A token bucket per client address (the preview route's rate limit).

Hand-written rather than a dependency: it is a dozen lines, and the clock is
passed in so the tests drive it without sleeping.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

MAX_CLIENTS = 1024  # addresses remembered; past that the fullest buckets are forgotten


@dataclass
class _Bucket:
    tokens: float
    at_s: float


class TokenBucket:
    """`rate_per_s` requests a second per client, with bursts of up to `burst`."""

    def __init__(self, rate_per_s: float, burst: int, clock: Callable[[], float]) -> None:
        self.rate_per_s = rate_per_s
        self.burst = burst
        self.clock = clock
        self._buckets: dict[str, _Bucket] = {}
        self._lock = threading.Lock()

    def take(self, client: str) -> float:
        """0 if `client` may go now (one token taken), else the seconds until it may."""
        now = self.clock()
        with self._lock:
            b = self._buckets.get(client)
            if b is None:
                if len(self._buckets) >= MAX_CLIENTS:
                    self._buckets.clear()
                b = self._buckets[client] = _Bucket(float(self.burst), now)
            b.tokens = min(float(self.burst), b.tokens + (now - b.at_s) * self.rate_per_s)
            b.at_s = now
            if b.tokens >= 1.0:
                b.tokens -= 1.0
                return 0.0
            return (1.0 - b.tokens) / self.rate_per_s
