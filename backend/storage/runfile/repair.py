"""Repairing a file a killed writer left: its SWMR contents and its tail journal (the rows
and events since its last flush) rewritten as one plain, finished file, atomically. A file
killed while its final attributes were being written (a closed run's, opened plainly, so
flagged "open for write" for good) is read from a copy with the flags cleared
(superblock.py) and keeps the final state it had got."""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.errors import CorruptRunFile
from smalab.backend.storage.runfile.journal import JournalUnreadable, Tail, journal_path, read_tail
from smalab.backend.storage.runfile.layout import columns, storage_error
from smalab.backend.storage.runfile.plain import write_plain
from smalab.backend.storage.runfile.reader import event_of, read
from smalab.backend.storage.runfile.superblock import clear_flags, left_open_for_write

log = logging.getLogger("smalab")

LOST_KIND = "server_lost"  # the event a repair adds when it is given a note
JOURNAL_LOST = "its journal was unreadable ({why}): the rows and events since the file's last flush are lost"


def repair(path: Path, final_attrs: dict[str, Any], note: str | None = None) -> int:
    """Rewrite a file left by a killed writer as a plain, finished one (atomically), with the
    rows and events of its journal the file had not yet got, and then, given `note`, one
    event of kind `server_lost` stamped with the last row's tick, rig time and wall clock,
    its `text` the note. Returns how many rows came from the journal. Raises CorruptRunFile
    (unreadable) or StorageError (no room for the copy); the file is left as it was then."""
    attrs, cols, events = _read_killed(path)
    finished = attrs.get("state") not in (None, "running")  # killed writing its final attributes
    jpath = journal_path(path)
    lost: str | None = None
    try:
        tail = read_tail(jpath)
    except (OSError, JournalUnreadable) as exc:
        lost = JOURNAL_LOST.format(why=exc)
        log.error("run file %s: %s", path, lost)
        tail = None
    replayed = 0
    if tail is not None:
        replayed = _replay(cols, events, tail)
    if finished:  # the run ended before the server did: its own state and reason stand
        final_attrs = {k: v for k, v in final_attrs.items() if k not in ("state", "reason")}
    elif note is not None:
        text = note if lost is None else f"{note}. {lost[0].upper()}{lost[1:]}"
        events.append(_lost(cols, attrs, tail, text))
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
    try:
        jpath.unlink(missing_ok=True)
    except OSError as exc:  # a directory of that name, say: not ours to remove
        log.error("run file %s: %s left as it is (%s)", path, jpath, exc)
    return replayed


def _read_killed(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]], list[dict[str, Any]]]:
    """`read`, and for a file a plain writer was killed with open, `read` of a copy of it
    with its superblock's flags cleared. Raises CorruptRunFile."""
    try:
        return read(path)
    except CorruptRunFile:
        if not left_open_for_write(path):
            raise
    copy = path.with_name(path.name + ".unflagged")
    try:
        shutil.copyfile(path, copy)
        clear_flags(copy)
        log.warning("run file %s: left open for write by a killed writer; read with its flags cleared", path)
        return read(copy)
    except (OSError, ValueError) as exc:
        raise CorruptRunFile(path, f"left open for write; its flags could not be cleared: {exc}") from None
    finally:
        copy.unlink(missing_ok=True)


def _replay(cols: dict[str, NDArray[Any]], events: list[dict[str, Any]], tail: Tail) -> int:
    """The journal's rows that run on from the file's last tick, one by one, and its events
    that run on from the file's count, into `cols` and `events` (a kill between the file's
    flush and the journal's truncation leaves both holding some: those are taken once). A
    gap ends each: what follows it is not the writer's (garbled bytes, another run)."""
    n_events = len(events)
    by_index = dict(tail.events)
    while n_events in by_index:  # the next one each time: a gap ends them
        events.append(event_of(by_index.pop(n_events)))
        n_events += 1
    if not tail.rows:
        return 0
    rows = np.concatenate(tail.rows)
    ticks = rows["tick"].astype(np.int64)
    if len(cols["tick"]):
        first = int(cols["tick"][-1]) + 1
    else:  # an empty file: from the journal's first row of the run on
        later = ticks[ticks >= tail.tick0]
        first = int(later[0]) if len(later) else tail.tick0
    at = np.flatnonzero(ticks == first)
    start = int(at[0]) if len(at) else len(ticks)
    off = np.flatnonzero(ticks[start:] != np.arange(first, first + len(ticks) - start))
    rows = rows[start : start + (int(off[0]) if len(off) else len(ticks) - start)]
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
