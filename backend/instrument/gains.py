"""The gains: what was requested and what the loop applied, kept apart.

A PATCH is a partial update; it is merged into the requested gains under this
book's lock (so concurrent changes never lose one another), numbered, and
sent to the loop with its number. The loop applies the newest at the next
PWM period and reports the numbers it carried; the report updates "applied"
only, never "requested". Each accepted change becomes one `gains_changed`
event in the run's file: its values, when it was requested and the tick it
applied at. A change for one wire (during a run) is merged over that wire's
last change in the run, else over the gains requested for every wire; it
changes neither "requested" nor "applied" (those are every wire's).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.loop import messages as m


@dataclass(frozen=True)
class GainRequest:
    request_id: int
    requested_wall_s: float
    paper: PaperGains
    model: ModelGains
    wire: int | None = None  # None: every wire


class GainsBook:
    def __init__(self, send: Callable[[m.Command], None]) -> None:
        self._send = send
        self._lock = threading.Lock()
        self.requested: tuple[PaperGains, ModelGains] = (PaperGains(), ModelGains())
        self.applied: tuple[PaperGains, ModelGains] = self.requested
        self._next_id = 1
        self._pending: dict[int, GainRequest] = {}  # sent, not yet reported applied
        self._wire: dict[int, tuple[PaperGains, ModelGains]] = {}  # one wire's changes in this run

    def merged(
        self, paper: Mapping[str, float] | None, model: Mapping[str, float] | None
    ) -> tuple[PaperGains, ModelGains]:
        """The requested gains with this partial update over them (changes nothing)."""
        p, mo = self.requested
        return replace(p, **(paper or {})), replace(mo, **(model or {}))

    def update(
        self, paper: Mapping[str, float] | None, model: Mapping[str, float] | None, wire: int | None = None
    ) -> GainRequest:
        """Merge a partial update into the requested gains (or, with `wire`, into that wire's)
        and send it (raises Unavailable)."""
        with self._lock:
            p, mo = self._wire.get(wire, self.requested) if wire is not None else self.requested
            new_paper, new_model = replace(p, **(paper or {})), replace(mo, **(model or {}))
            req = GainRequest(self._next_id, time.time(), new_paper, new_model, wire)
            self._send(m.SetGains(new_paper, new_model, req.request_id, wire))  # sent in the order numbered
            self._next_id += 1
            if wire is None:
                self.requested = (new_paper, new_model)
                self._wire.clear()  # the loop sets every wire's gains: one wire's changes are over
            else:
                self._wire[wire] = (new_paper, new_model)
            self._pending[req.request_id] = req
            return req

    def run_ended(self) -> None:
        """One wire's changes end with their run: the next run's programs start from its own
        gains. (Cleared at the end, not at the loop's report of the start: a change accepted
        between the run's start and that report was wiped, and the next merged over it.)"""
        with self._lock:
            self._wire.clear()

    def on_applied(self, ev: m.GainsApplied) -> list[dict[str, Any]]:
        """The loop's report: "applied" updated; one file event per request it carried."""
        with self._lock:
            if ev.wire is None:
                self.applied = (PaperGains(**ev.paper), ModelGains(**ev.model))
            out = []
            for rid in ev.request_ids:
                req = self._pending.pop(rid, None)
                if req is None:
                    continue
                out.append(
                    {
                        "kind": "gains_changed",
                        "request_id": rid,
                        "requested_wall_s": req.requested_wall_s,
                        "applied_tick": ev.tick,
                        "superseded": rid != max(ev.request_ids),
                        "wire": req.wire,
                        "paper": asdict(req.paper),
                        "model": asdict(req.model),
                    }
                )
            return out

    def forget_pending(self) -> None:
        """A new loop process knows none of the old one's requests: send the requested gains again."""
        with self._lock:
            self._pending.clear()
            self._wire.clear()
            paper, model = self.requested
            self._send(m.SetGains(paper, model, 0))
