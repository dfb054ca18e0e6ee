"""Pacing against absolute deadlines, and the lateness histogram.

Sleep until shortly before the deadline, then spin: a plain sleep overshoots
by the scheduler's granularity, a pure spin burns a core.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

# Histogram bins in µs: 0-1 µs, then 1..1e7 µs at 20 bins per decade.
_EDGES_US = np.concatenate([[0.0], np.logspace(0, 7, 141)])


def wait_until(deadline_s: float, spin_s: float = 0.0003) -> float:
    """Return at deadline_s (time.perf_counter) or later; returns the time."""
    now = time.perf_counter()
    slack = deadline_s - now - spin_s
    if slack > 0:
        time.sleep(slack)
    now = time.perf_counter()
    while now < deadline_s:
        now = time.perf_counter()
    return now


@dataclass
class Lateness:
    """Counts ticks, late ticks and a log histogram of how late each tick was."""

    late_threshold_us: float = 1000.0

    def __post_init__(self) -> None:
        self.counts = np.zeros(len(_EDGES_US), dtype=np.int64)
        self.ticks = 0
        self.late = 0
        self.max_us = 0.0

    def add(self, lateness_us: float) -> None:
        self.ticks += 1
        if lateness_us > self.late_threshold_us:
            self.late += 1
        if lateness_us > self.max_us:
            self.max_us = lateness_us
        i = int(np.searchsorted(_EDGES_US, max(lateness_us, 0.0), side="right")) - 1
        self.counts[min(i, len(self.counts) - 1)] += 1

    def percentile(self, q: float) -> float:
        """The upper edge (µs) of the bin holding the q-th percentile; 0 with no ticks."""
        if self.ticks == 0:
            return 0.0
        target = math.ceil(q / 100.0 * self.ticks)
        i = int(np.searchsorted(np.cumsum(self.counts), max(target, 1)))
        upper = _EDGES_US[i + 1] if i + 1 < len(_EDGES_US) else _EDGES_US[-1]
        return float(min(upper, self.max_us))

    def snapshot(self) -> dict[str, float | int]:
        return {
            "ticks": self.ticks,
            "late_ticks": self.late,
            "p50": self.percentile(50),
            "p99": self.percentile(99),
            "p999": self.percentile(99.9),
            "max": self.max_us,
        }
