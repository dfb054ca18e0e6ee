"""The loop link: the backend's end of the loop process.

Spawns the loop process (with its command pipe, event channel and telemetry
ring), sends it commands, hands over what it produced (events, and ring rows
read from a position that moves only when the caller commits it), and says
when it has died so that the instrument can restart it latched off.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.errors import Unavailable
from smalab.backend.loop import messages as m
from smalab.backend.loop.channel import EventChannel
from smalab.backend.loop.config import LoopConfig
from smalab.backend.loop.process import loop_main
from smalab.backend.loop.ring import TelemetryRing

RING_CAPACITY = 1 << 16  # rows: 131 s at 500 Hz, 6.5 s at 20x speed
RESPAWN_MIN_S = 2.0  # a loop that dies at once is not restarted in a tight circle


class LoopLink:
    def __init__(self, n_wires: int, capacity: int = RING_CAPACITY, n_joints: int = 0) -> None:
        self.n_wires = n_wires
        self.n_joints = n_joints
        self.capacity = capacity
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()  # the command pipe is written from several threads
        self._proc: Any = None
        self._cmd: Any = None
        self._events: EventChannel | None = None
        self.ring: TelemetryRing | None = None
        self.position = 0  # the next ring row the backend has not yet handled
        self._last_spawn = 0.0
        self.closing = False

    def spawn(self, cfg: LoopConfig) -> None:
        if self.ring is None:
            self.ring = TelemetryRing.create(self.n_wires, self.capacity, self.n_joints)
        self._last_spawn = time.monotonic()
        parent, child = self._ctx.Pipe()
        if self._events is not None:
            self._events.close()
        self._events = EventChannel(self._ctx)
        with self._lock:
            self._cmd = parent
        self._proc = self._ctx.Process(
            target=loop_main,
            args=(cfg, child, self._events, self.ring.name, self.capacity),
            name="smalab-loop",
            daemon=True,
        )
        self._proc.start()
        child.close()

    def send(self, cmd: m.Command) -> None:
        with self._lock:
            if self._cmd is None:
                raise Unavailable("the control loop is not running")
            self._cmd.send(cmd)

    def events(self) -> list[m.Event]:
        return self._events.drain() if self._events is not None else []

    def peek(self) -> tuple[NDArray[np.void], int, int]:
        """(rows since the committed position, the position after them, rows lost to an overrun)."""
        assert self.ring is not None
        return self.ring.read_since(self.position)

    def commit(self, position: int) -> None:
        """The rows before `position` are recorded and handed on."""
        self.position = position

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def died(self) -> int | None:
        """The exit code of a loop process that died on its own (None: alive, closing, or just spawned)."""
        if self._proc is None or self._proc.is_alive() or self.closing:
            return None
        if time.monotonic() - self._last_spawn < RESPAWN_MIN_S:
            return None
        return int(self._proc.exitcode if self._proc.exitcode is not None else -1)

    def stop(self) -> None:
        """Ask the loop to shut down (outputs off), wait, and kill it if it will not go."""
        self.closing = True
        try:
            self.send(m.Shutdown())
        except (Unavailable, OSError, ValueError):
            pass
        if self._proc is not None:
            self._proc.join(5.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(2.0)

    def close(self) -> None:
        if self.ring is not None:
            self.ring.close()
