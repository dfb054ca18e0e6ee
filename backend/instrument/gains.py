"""The gains: what was requested and what the loop applied, kept apart.

A PATCH is a partial update; it is merged into the requested gains under this
book's lock (so concurrent changes never lose one another), numbered, and
sent to the loop with its number. The loop applies the newest at the next
PWM period and reports the numbers it carried; the report updates "applied"
only, never "requested". Each accepted change becomes one `gains_changed`
event in the run's file: its values, when it was requested and the tick it
applied at.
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


class GainsBook:
    def __init__(self, send: Callable[[m.Command], None]) -> None:
        self._send = send
        self._lock = threading.Lock()
        self.requested: tuple[PaperGains, ModelGains] = (PaperGains(), ModelGains())
        self.applied: tuple[PaperGains, ModelGains] = self.requested
        self._next_id = 1
        self._pending: dict[int, GainRequest] = {}  # sent, not yet reported applied

    def merged(
        self, paper: Mapping[str, float] | None, model: Mapping[str, float] | None
    ) -> tuple[PaperGains, ModelGains]:
        """The requested gains with this partial update over them (changes nothing)."""
        p, mo = self.requested
        return replace(p, **(paper or {})), replace(mo, **(model or {}))

    def update(self, paper: Mapping[str, float] | None, model: Mapping[str, float] | None) -> GainRequest:
        """Merge a partial update into the requested gains and send it (raises Unavailable)."""
        with self._lock:
            new_paper, new_model = self.merged(paper, model)
            req = GainRequest(self._next_id, time.time(), new_paper, new_model)
            self._send(m.SetGains(new_paper, new_model, req.request_id))  # sent in the order numbered
            self._next_id += 1
            self.requested = (new_paper, new_model)
            self._pending[req.request_id] = req
            return req

    def on_applied(self, ev: m.GainsApplied) -> list[dict[str, Any]]:
        """The loop's report: "applied" updated; one file event per request it carried."""
        with self._lock:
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
                        "paper": asdict(req.paper),
                        "model": asdict(req.model),
                    }
                )
            return out

    def forget_pending(self) -> None:
        """A new loop process knows none of the old one's requests: send the requested gains again."""
        with self._lock:
            self._pending.clear()
            paper, model = self.requested
            self._send(m.SetGains(paper, model, 0))
