"""The loop's events on their way to the backend.

One small interface so the transport can change without touching either side:
the loop process calls `put(event)` (it must never block the tick), the backend
calls `drain()` for everything that has arrived.

The transport is a one-way OS pipe, written by the loop's own thread with
non-blocking writes. A multiprocessing queue (what this was) starts a feeder
thread in the loop process: it shares the loop's GIL, inherits its SCHED_FIFO
priority, and pickles and writes while the tick waits for the GIL. Here an
event is pickled on the tick that emits it (a few µs for these small
records) and written as far as the pipe takes; what does not fit stays in the
loop's outbox and is written on later ticks (`flush()`, called every wake).
The outbox is bounded: past `OUTBOX_BYTES` (the backend has not read for a
long while), routine events (stats, refusals, resets) are dropped and counted
in `dropped`, which the loop reports in its stats; the events a run's record
depends on (run started/ended, trips, gains applied, ...) are never dropped,
and the loop flushes its outbox before its process ends.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import struct
from multiprocessing.connection import Connection
from multiprocessing.context import SpawnContext

from smalab.backend.loop import messages as m

OUTBOX_BYTES = 1 << 20  # 1 MiB: minutes of routine events with nobody reading
DROPPABLE = frozenset({"stats", "refused", "reset"})  # the loop's state is unaffected by losing one
_LEN = struct.Struct("<I")


class EventChannel:
    """Created by the backend before it spawns the loop, and passed to it (picklable)."""

    def __init__(self, ctx: SpawnContext) -> None:
        self._reader: Connection
        self._writer: Connection
        self._reader, self._writer = ctx.Pipe(duplex=False)
        self._out = bytearray()  # the loop's side: written when the pipe has room
        self._in = bytearray()  # the backend's side: a partial frame
        self._blocking_set = False
        self.dropped = 0  # routine events dropped (loop side)

    def __getstate__(self) -> dict[str, object]:
        # Only the pipe's ends travel to the spawned loop; buffers start empty there.
        return {"_reader": self._reader, "_writer": self._writer}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._out, self._in = bytearray(), bytearray()
        self._blocking_set = False
        self.dropped = 0

    # -- the loop's side ---------------------------------------------------
    def put(self, event: m.Event) -> None:
        """Hand one event on; never blocks (see the module's docstring)."""
        if len(self._out) >= OUTBOX_BYTES and event.kind in DROPPABLE:
            self.dropped += 1
            return
        body = pickle.dumps(event, protocol=pickle.HIGHEST_PROTOCOL)
        self._out += _LEN.pack(len(body))
        self._out += body
        self.flush()

    def flush(self) -> int:
        """Write what the pipe takes now; returns the bytes still waiting."""
        if not self._out:
            return 0
        fd = self._writer.fileno()
        if not self._blocking_set:
            os.set_blocking(fd, False)
            self._blocking_set = True
        try:
            n = os.write(fd, self._out)
        except BlockingIOError:
            n = 0
        del self._out[:n]
        return len(self._out)

    def pending(self) -> int:
        """Bytes in the outbox, not yet in the pipe."""
        return len(self._out)

    # -- the backend's side ------------------------------------------------
    def drain(self) -> list[m.Event]:
        """The backend's side: every event that has arrived, oldest first."""
        out: list[m.Event] = []
        with contextlib.suppress(OSError, EOFError, ValueError):
            while self._reader.poll():
                chunk = os.read(self._reader.fileno(), 1 << 16)
                if not chunk:
                    break  # the loop's end closed
                self._in += chunk
        at = 0
        while len(self._in) - at >= _LEN.size:
            (n,) = _LEN.unpack_from(self._in, at)
            if len(self._in) - at - _LEN.size < n:
                break
            out.append(pickle.loads(self._in[at + _LEN.size : at + _LEN.size + n]))
            at += _LEN.size + n
        del self._in[:at]
        return out

    def close(self) -> None:
        """The backend's side, when the loop process is gone."""
        self._reader.close()
        self._writer.close()
