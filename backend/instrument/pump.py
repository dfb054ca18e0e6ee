"""The pump: the loop's events and telemetry rows into the backend, about 50 times a second.

Each round takes the loop's events and the ring rows since the committed
position; under the instrument's lock it dispatches each event (a handler
that raises is logged, the others still run) and records the rows (the
instrument's `tend`: the run's file, the run queue, the loop's supervision);
then it hands the batch and the events to the listeners (each guarded); only
then does the ring position move on. A failure anywhere drops no rows.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.instrument.link import LoopLink
from smalab.backend.instrument.listeners import Listener, Notification, Telemetry
from smalab.backend.loop import messages as m

log = logging.getLogger("smalab")

PUMP_S = 0.02  # the pump's period: telemetry batches about 50 times a second


class Pump:
    def __init__(
        self,
        link: LoopLink,
        lock: threading.RLock,
        dispatch: Callable[[m.Event], None],
        tend: Callable[[NDArray[np.void]], None],
    ) -> None:
        self.link, self.lock, self.dispatch, self.tend = link, lock, dispatch, tend
        self._listeners: list[Listener] = []
        self._stop = threading.Event()
        self.thread: threading.Thread | None = None

    @property
    def alive(self) -> bool:
        return self.thread is not None and self.thread.is_alive()

    def start(self) -> None:
        self._stop.clear()
        self.thread = threading.Thread(target=self._run, name="smalab-pump", daemon=True)
        self.thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self.thread is not None:
            self.thread.join(timeout_s)

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        with self.lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self.lock, contextlib.suppress(ValueError):
                self._listeners.remove(listener)

        return unsubscribe

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.once()
            except Exception:
                log.exception("telemetry pump failed; carrying on")
            self._stop.wait(PUMP_S)

    def once(self) -> None:
        """Events dispatched, rows recorded, then both handed on; only then the ring position moves."""
        events = self.link.events()
        rows, position, lost = self.link.peek()
        if lost:
            log.warning("telemetry ring overran: %d rows lost", lost)
        with self.lock:
            for ev in events:
                try:
                    self.dispatch(ev)
                except Exception:
                    log.exception("handling the loop's %s event failed", ev.kind)
            self.tend(rows)
        if len(rows):
            self._notify(Telemetry(rows))
        for ev in events:
            self._notify(ev)
        self.link.commit(position)

    def notify(self, note: Notification) -> None:
        """Hand the listeners a notification that is not the loop's (a note added by the API)."""
        self._notify(note)

    def _notify(self, note: Notification) -> None:
        for listener in list(self._listeners):
            try:
                listener(note)
            except Exception:  # a broken listener must not stop the pump nor the others
                log.exception("listener failed")


def row_dict(row: np.void) -> dict[str, Any]:
    """A ring row as JSON-ready values (NaN as None)."""
    out: dict[str, Any] = {}
    for name in row.dtype.names or ():
        v = row[name]
        if isinstance(v, np.ndarray):
            out[name] = [None if isinstance(x, float) and math.isnan(x) else x.item() for x in v]
        else:
            item = v.item()
            out[name] = None if isinstance(item, float) and math.isnan(item) else item
    return out
