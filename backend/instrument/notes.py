"""The operator's notes: a text at a run time of a run, kept with the run's events in its file.

A note on the run being recorded goes through its writer (flushed with its rows, under the
instrument's lock as the pump's flushes are); a note on a finished run is added to its closed
file by `runnotes.append_events` (a copy that replaces the file: nothing is lost if the
process dies mid-write). Either way the note is an event like the loop's: kind "note", the tick
and rig time it refers to, the wall clock it was written at, and its text.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from smalab.backend.errors import Conflict, Invalid, NotFound, Unavailable
from smalab.backend.instrument.listeners import NoteAdded
from smalab.backend.instrument.recorder import Recorder
from smalab.backend.storage import runfile, runnotes
from smalab.backend.storage.index import Index

MAX_NOTE_CHARS = 2000


def note_record(tick0: int, tick_s: float, run_t_s: float, text: str, wall_s: float) -> dict[str, Any]:
    """The stored event: at the tick nearest run time `run_t_s` of a run that started at `tick0`."""
    tick = tick0 + round(run_t_s / tick_s)
    at = {"tick": tick, "t_s": tick * tick_s, "run_t_s": (tick - tick0) * tick_s}
    return {"kind": "note", **at, "wall_s": wall_s, "text": text}


def _check(rid: int, run_t_s: float, text: str, elapsed_s: float, tick_s: float) -> None:
    if not text.strip():
        raise Invalid("a note needs some text")
    if len(text) > MAX_NOTE_CHARS:
        raise Invalid(f"a note is at most {MAX_NOTE_CHARS} characters (this one has {len(text)})")
    if not math.isfinite(run_t_s) or run_t_s < 0 or run_t_s > elapsed_s + tick_s:
        raise Invalid(f"t_s {run_t_s} s is not within run {rid} (0 to {elapsed_s:.3f} s so far)")


class Notes:
    def __init__(
        self,
        recorder: Recorder,
        index: Index,
        lock: threading.RLock,
        tick_s: float,
        notify: Callable[[NoteAdded], None] = lambda _: None,
    ) -> None:
        self.recorder, self.index, self.lock, self.tick_s = recorder, index, lock, tick_s
        self.notify = notify  # the listeners (the WebSocket's clients draw its marker)

    def add(self, rid: int, run_t_s: float, text: str) -> dict[str, Any]:
        """`_add`, then the listeners told."""
        record = self._add(rid, run_t_s, text)
        self.notify(NoteAdded(rid, record))
        return record

    def _add(self, rid: int, run_t_s: float, text: str) -> dict[str, Any]:
        """Note `text` at run time `run_t_s` (s from the run's start) of run `rid`; the stored
        event. NotFound (no run, or its file gone), Conflict (not started), Invalid (no text, too
        long, a time outside the run), Unavailable (its file not being written): nothing stored."""
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state in ("queued", "planning"):
            raise Conflict(f"run {rid} has not started: a note needs a time within it")
        with self.lock:  # the pump flushes the writer under this lock: its buffer is ours now
            rec = self.recorder.rec
            if rec is not None and rec.run_id == rid:
                if rec.writer is None or rec.fault is not None:
                    why = rec.fault or "its file could not be made"
                    raise Unavailable(f"run {rid} is not being recorded ({why}): the note was not kept")
                elapsed = max(0.0, (self.recorder.last_tick - rec.tick0) * self.tick_s)
                _check(rid, run_t_s, text, elapsed, self.tick_s)
                record = note_record(rec.tick0, self.tick_s, run_t_s, text, time.time())
                rec.writer.event(record)
                return record
        path = Path(run.path)
        if not path.exists():
            if run.state == "running":
                raise Conflict(f"run {rid} is starting (its file is not made yet): try again in a moment")
            if run.started_s is None:  # removed from the queue, or refused before it started
                raise Conflict(f"run {rid} has no file (it never started): there is nothing to note")
            why = f" (run {rid} ended {run.state}: {run.reason})" if run.reason else ""
            raise NotFound(f"run {rid}'s file {path.name} is missing: the note was not kept{why}")
        events = runfile.read_events(path)
        tick0 = next((e["tick"] for e in events if e.get("kind") == "run_started" and "tick" in e), None)
        if not isinstance(tick0, int):
            raise Conflict(f"run {rid}'s file has no run_started event to time a note from")
        elapsed = runnotes.last_run_time(path) or 0.0
        _check(rid, run_t_s, text, elapsed, self.tick_s)
        record = note_record(tick0, self.tick_s, run_t_s, text, time.time())
        runnotes.append_events(path, [record])
        return record
