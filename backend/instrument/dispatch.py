"""The loop's events, dispatched by kind.

One `case` per event dataclass, ending in `assert_never`: a new kind that
nobody handles fails mypy instead of being found by a traceback. The pump
calls it for each event, under the instrument's lock, before the rows of the
same batch are recorded.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import assert_never

from smalab.backend.instrument.gains import GainsBook
from smalab.backend.instrument.health import LoopView
from smalab.backend.instrument.recorder import Recorder
from smalab.backend.instrument.runs import RunQueue
from smalab.backend.loop import messages as m

log = logging.getLogger("smalab")


class EventDispatch:
    def __init__(
        self,
        view: LoopView,
        recorder: Recorder,
        queue: RunQueue,
        gains: GainsBook,
        ready: threading.Event,
        start_next: Callable[[], None],
    ) -> None:
        self.view, self.recorder, self.queue, self.gains = view, recorder, queue, gains
        self.ready, self.start_next = ready, start_next

    def __call__(self, ev: m.Event) -> None:
        rec, view = self.recorder, self.view
        match ev:
            case m.LoopReady():
                view.realtime = {"sched_fifo": ev.sched_fifo, "mlock": ev.mlock}
                if ev.tripped:
                    view.tripped = ev.tripped
            case m.DriverOpen():
                view.ready, view.driver_error = True, None
                self.ready.set()
            case m.DriverFailed():
                view.driver_error = ev.message
                log.error("the rig's driver could not start: %s", ev.message)
                self.ready.set()
            case m.Stats():
                view.stats = {
                    **ev.lateness,
                    "events_dropped": ev.events_dropped,
                    "gc_max_us": ev.gc_max_us,
                    "sim_speed_actual": ev.sim_speed_actual,
                    "sim_slowed_s": ev.sim_slowed_s,
                }
            case m.Tripped():
                view.tripped = ev.reason
                self.queue.cancel_queued(f"the rig tripped ({ev.reason})")
                rec.event(ev.run_id, ev.record(), always=True)
            case m.ResetDone():
                view.tripped = None
                rec.event(None, ev.record(), always=True)
                self.start_next()
            case m.RunStarted():
                claim = self.queue.started(ev.run_id)
                if claim is not None:
                    rec.start(claim.run_id, claim.path, claim.attrs, ev.tick, claim.duration_s)
                rec.event(ev.run_id, ev.record())
            case m.PreheatDone():
                rec.preheat_done(ev.run_id, ev.start_s)
                rec.event(ev.run_id, ev.record())
            case m.RunEnded():
                self.gains.run_ended()
                rec.event(ev.run_id, ev.record())
                rec.ended(ev.run_id, ev.tick, ev.state, ev.reason)
            case m.GainsApplied():
                rec.event(ev.run_id, ev.record())
                for change in self.gains.on_applied(ev):
                    rec.event(None, change, always=True)
            case m.Refused():
                if ev.run_id is not None:
                    self.queue.refused(ev.run_id, ev.reason)
                    rec.refused(ev.run_id)
                    self.start_next()
            case m.LoopError():
                log.error("the control loop failed:\n%s", ev.traceback)
            case _:
                assert_never(ev)
