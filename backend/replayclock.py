"""Where a replay of a stored run is in the run's time: one timeline that the panel plays,
pauses, scrubs and speeds up, and the 3D view follows. Pure: the wall clock is passed in
(monotonic seconds), so it is tested without waiting."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass
class ReplayClock:
    """Run time `t_s` (s) at wall time `at_s` (s), moving at `speed` times real time unless
    paused; it stops at the run's end (`end_s`, s)."""

    end_s: float
    t_s: float = 0.0
    speed: float = 1.0
    paused: bool = False
    at_s: float = 0.0

    def now(self, wall_s: float) -> float:
        """The run time (s) the replay is at, at wall time `wall_s`."""
        if self.paused:
            return self.t_s
        return min(self.t_s + max(wall_s - self.at_s, 0.0) * self.speed, self.end_s)

    def ended(self, wall_s: float) -> bool:
        return self.now(wall_s) >= self.end_s

    def set(
        self,
        wall_s: float,
        *,
        t_s: float | None = None,
        speed: float | None = None,
        paused: bool | None = None,
    ) -> None:
        """Move, speed up or pause from `wall_s` on; what is None is kept (the time where the
        replay is now)."""
        self.t_s = self.now(wall_s) if t_s is None else min(max(t_s, 0.0), self.end_s)
        self.at_s = wall_s
        if speed is not None:
            self.speed = speed
        if paused is not None:
            self.paused = paused


def row_at(t_s: NDArray[np.float64], t: float) -> int:
    """The index of the table row in force at run time `t` (s): the last row that started at or
    before it (the first row before the run's first tick)."""
    k = int(np.searchsorted(t_s, t, side="right")) - 1
    return min(max(k, 0), len(t_s) - 1)
