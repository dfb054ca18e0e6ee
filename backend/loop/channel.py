"""The loop's events on their way to the backend.

One small interface so the transport can change without touching either side:
the loop process calls `put(event)` (it must never block the tick), the backend
calls `drain()` for everything that has arrived. Today a multiprocessing queue.
"""

from __future__ import annotations

import queue
from multiprocessing.context import SpawnContext
from typing import Any

from smalab.backend.loop import messages as m


class EventChannel:
    """Created by the backend before it spawns the loop, and passed to it (picklable)."""

    def __init__(self, ctx: SpawnContext) -> None:
        self._q: Any = ctx.Queue()

    def put(self, event: m.Event) -> None:
        """The loop's side: hand one event on."""
        self._q.put(event)

    def drain(self) -> list[m.Event]:
        """The backend's side: every event that has arrived, oldest first."""
        out: list[m.Event] = []
        while True:
            try:
                out.append(self._q.get_nowait())
            except (queue.Empty, OSError, ValueError, EOFError):
                return out

    def close(self) -> None:
        """The backend's side, when the loop process is gone."""
        self._q.close()
