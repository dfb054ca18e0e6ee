"""Repairing a file a killed writer left: its SWMR contents and its tail journal (the rows
and events since its last flush) rewritten as one plain, finished file, atomically."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.runfile.journal import Tail, journal_path, read_tail
from smalab.backend.storage.runfile.layout import columns, storage_error
from smalab.backend.storage.runfile.plain import write_plain
from smalab.backend.storage.runfile.reader import event_of, read

log = logging.getLogger("smalab")

LOST_KIND = "server_lost"  # the event a repair adds when it is given a note


def repair(path: Path, final_attrs: dict[str, Any], note: str | None = None) -> int:
    """Rewrite a file left by a killed writer as a plain, finished one (atomically), with the
    rows and events of its journal the file had not yet got, and then, given `note`, one
    event of kind `server_lost` stamped with the last row's tick, rig time and wall clock,
    its `text` the note. Returns how many rows came from the journal. Raises CorruptRunFile
    (unreadable) or StorageError (no room for the copy); the file is left as it was then."""
    attrs, cols, events = read(path)
    jpath = journal_path(path)
    try:
        tail = read_tail(jpath)
    except OSError as exc:
        log.error("run file %s: journal unreadable (%s): rows since its last flush lost", path, exc)
        tail = None
    replayed = 0
    if tail is not None:
        replayed = _replay(cols, events, tail)
    if note is not None:
        events.append(_lost(cols, attrs, tail, note))
    tmp = path.with_name(path.name + ".repair")
    try:
        write_plain(tmp, {**attrs, **final_attrs}, cols, events)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise storage_error(path, "replacing it with its repaired copy", exc) from None
    finally:
        tmp.unlink(missing_ok=True)
    path.with_name(path.name + ".reserve").unlink(missing_ok=True)  # a killed writer's
    jpath.unlink(missing_ok=True)
    return replayed


def _replay(cols: dict[str, NDArray[Any]], events: list[dict[str, Any]], tail: Tail) -> int:
    """The journal's rows past the file's last tick and its events past the file's count,
    into `cols` and `events` (a kill between the file's flush and the journal's truncation
    leaves both holding some: those are taken once)."""
    n_events = len(events)
    events.extend(event_of(text) for index, text in sorted(tail.events) if index >= n_events)
    if not tail.rows:
        return 0
    rows = np.concatenate(tail.rows)
    last = int(cols["tick"][-1]) if len(cols["tick"]) else -1
    rows = rows[rows["tick"].astype(np.int64) > last]
    if not len(rows):
        return 0
    extra = columns(rows, tail.tick0, tail.tick_s, tail.n_joints)
    for name in list(cols):
        if name in extra:
            cols[name] = np.concatenate([cols[name], extra[name].astype(cols[name].dtype)])
    return len(rows)


def _lost(
    cols: dict[str, NDArray[Any]], attrs: dict[str, Any], tail: Tail | None, note: str
) -> dict[str, Any]:
    """The event saying the server ended without closing the run, at its last row."""
    event: dict[str, Any] = {"kind": LOST_KIND}
    tick_s = tail.tick_s if tail is not None else attrs.get("tick_s")
    if len(cols["tick"]):
        tick = int(cols["tick"][-1])
        event["tick"] = tick
        if isinstance(tick_s, int | float):
            event["t_s"] = tick * float(tick_s)  # rig time, as every event's (the loop's stamp)
        if "wall_s" in cols and np.isfinite(cols["wall_s"][-1]):
            event["wall_s"] = float(cols["wall_s"][-1])
    event["text"] = note
    return event
