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


@dataclass
class Pacer:
    """The loop's wake deadlines, and what lateness means for the clock.

    Pure (every time is passed in). A wake advances the rig by a fixed number
    of ticks; its deadline is `t0 + wake * wake_s`. A wake far behind
    (over `rebase_s`) re-anchors the deadlines instead of racing to catch up.

    With a real driver a wake later than `trip_s` is a stall: the outputs were
    held for that long, so the loop trips. With the simulated rig nothing
    physical waited (the simulated time only moves as ticks are written), so
    `slows=True`: lateness never trips, the re-anchor slows the simulated
    clock, and `slowed_s` says how much wall time the clock fell behind.
    """

    wake_s: float
    trip_s: float
    slows: bool
    t0: float
    wake: int = 0
    slowed_s: float = 0.0

    @property
    def rebase_s(self) -> float:
        return 10.0 * self.wake_s

    def deadline(self) -> float:
        return self.t0 + self.wake * self.wake_s

    def woke(self, now: float) -> tuple[float, bool]:
        """Record a wake at `now` (s): (its lateness in s, whether it trips)."""
        late = now - self.deadline()
        self.wake += 1
        if late > self.rebase_s:
            self.t0 += late  # the next deadline is a wake from now
            if self.slows:
                self.slowed_s += late
        return late, (not self.slows) and late > self.trip_s


@dataclass
class SimClock:
    """The simulated clock's achieved speed, window by window (pure)."""

    asked_x: float
    tick_s: float
    _tick: int = 0
    _wall: float | None = None
    actual_x: float | None = None

    def sample(self, tick: int, wall_s: float) -> float | None:
        """The speed (x real time) since the previous sample; None on the first."""
        if self._wall is not None and wall_s > self._wall:
            self.actual_x = (tick - self._tick) * self.tick_s / (wall_s - self._wall)
        self._tick, self._wall = tick, wall_s
        return self.actual_x


def sim_clock_health(asked_x: float, stats: dict[str, object]) -> dict[str, object]:
    """The sim clock's part of the health, from the loop's latest stats event."""
    actual = stats.get("sim_speed_actual")
    actual_x = float(actual) if isinstance(actual, int | float) else None
    ratio = actual_x / asked_x if actual_x is not None and asked_x > 0 else None
    slowed = stats.get("sim_slowed_s", 0.0)
    note = None
    if ratio is not None and ratio < 0.95:
        note = f"running at {actual_x:.3g}x of the asked {asked_x:g}x: the loop cannot keep up"
    return {
        "asked_x": asked_x,
        "actual_x": actual_x,
        "ratio": ratio,
        "slowed_s": float(slowed) if isinstance(slowed, int | float) else 0.0,
        "note": note,
    }
