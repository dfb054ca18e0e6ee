"""A stored run replayed into the 3D view on its own thread: it draws the table row in force at
its clock's run time whenever that changes (about 30 times a second), and can be moved, paused
and sped up while it goes (the panel's timeline)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from smalab.backend.replayclock import ReplayClock, row_at
from smalab.backend.runtable import RunTable

log = logging.getLogger("smalab.view3d")
REDRAW_HZ = 30.0


class Replay:
    """One replay of run `run_id`. At the run's end it ends (`on_end`: the view goes back to live
    telemetry), or with `hold` it pauses on the last frame until moved or stopped."""

    def __init__(
        self,
        run_id: int,
        table: RunTable,
        clock: ReplayClock,
        hold: bool,
        draw: Callable[[int], None],
        on_end: Callable[[Replay], None],
    ) -> None:
        self.run_id = run_id
        self.table = table
        self.clock = clock
        self.hold = hold
        self.shown_s = float(table.t_s[row_at(table.t_s, clock.t_s)])  # the run time drawn last, s
        self._draw = draw
        self._on_end = on_end
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, name="smalab-replay", daemon=True)

    def start(self) -> None:
        self.thread.start()

    @property
    def alive(self) -> bool:
        return self.thread.is_alive() and not self._stop.is_set()

    def move(
        self, wall_s: float, *, t_s: float | None, speed: float | None, paused: bool | None, hold: bool | None
    ) -> None:
        with self._lock:
            self.clock.set(wall_s, t_s=t_s, speed=speed, paused=paused)
            if hold is not None:
                self.hold = hold

    def stop(self) -> None:
        self._stop.set()
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.thread.join(2.0)

    def state(self) -> dict[str, Any]:
        """Its run, the run time it shows (s), its speed, paused, the run's end (s), hold."""
        with self._lock:
            return {
                "run_id": self.run_id,
                "t_s": self.shown_s,
                "speed": self.clock.speed,
                "paused": self.clock.paused,
                "end_s": self.clock.end_s,
                "hold": self.hold,
            }

    def _loop(self) -> None:
        last = -1
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                with self._lock:
                    t = self.clock.now(now)
                    ended = not self.clock.paused and self.clock.ended(now)
                    if ended and self.hold:
                        self.clock.set(now, paused=True)
                k = row_at(self.table.t_s, t)
                if k != last:
                    self.shown_s = float(self.table.t_s[k])
                    self._draw(k)
                    last = k
                if ended and not self.hold:
                    break
                self._stop.wait(1.0 / REDRAW_HZ)
        except Exception:  # a viewer problem must not end the view
            log.exception("3D view replay failed")
        finally:
            self._on_end(self)
