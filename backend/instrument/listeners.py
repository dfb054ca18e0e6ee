"""What the instrument hands its listeners (the WebSocket hub, the 3D view):
every telemetry batch and every loop event, typed. A listener matches on the
notification; `assert_never` makes a kind it forgets a type error."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from smalab.backend.loop import messages as m


@dataclass(frozen=True)
class Telemetry:
    """Every tick's ring row since the last batch (about 50 batches a second)."""

    rows: NDArray[np.void]


@dataclass(frozen=True)
class NoteAdded:
    """An operator's note stored on run `run_id` (the event as its file keeps it)."""

    run_id: int
    record: dict[str, Any]


@dataclass(frozen=True)
class PlanningNote:
    """Run `run_id`'s heating plans (the `planned` controller): being made (about estimate_s in
    all), or given up (stopped, failed: `reason`); once made, the loop's run_started follows."""

    run_id: int
    phase: str  # planning, stopped
    wall_s: float
    estimate_s: float | None = None
    reason: str | None = None


Notification = Telemetry | m.Event | NoteAdded | PlanningNote


class Listener(Protocol):
    def __call__(self, note: Notification, /) -> None:
        """Called from the pump thread; must not block. An exception is logged, nothing lost."""
        ...
