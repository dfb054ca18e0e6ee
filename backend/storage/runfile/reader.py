"""Reading run files: a finished one plainly, one a killed server left in SWMR mode (never
a truncated one: see `open_for_read`); attributes, columns or events alone. Every failure
is a CorruptRunFile naming the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
from numpy.typing import NDArray

from smalab.backend.storage.errors import CorruptRunFile
from smalab.backend.storage.runfile.layout import (
    DERIVED,
    H5_ERRORS,
    JOINT_DERIVED,
    OPTIONAL,
    PER_JOINT,
    PER_TICK,
    PER_WIRE,
    READ_ERRORS,
    attr_lock,
    attr_value,
    why,
)


def open_for_read(path: Path) -> h5py.File:
    """A finished file opens plainly; one left mid-write by a killed server in SWMR mode.
    Raises CorruptRunFile naming the file when neither works."""
    if not path.exists():
        raise CorruptRunFile(path, "the file is missing")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        if "already open for write" not in str(exc):  # libhdf5's words for the SWMR writer's flag
            raise CorruptRunFile(path, why(exc)) from None
    # Only a file a killed writer left flagged is opened as an SWMR reader: on a truncated
    # file that reader retries its metadata reads without end, holding h5py's global lock
    # (every other file of the server then waits). Seen: a finished file cut to 100 kB.
    short = _truncated(path)
    if short:
        raise CorruptRunFile(path, short)
    try:
        return h5py.File(path, "r", libver="latest", swmr=True)
    except H5_ERRORS as exc:
        raise CorruptRunFile(path, why(exc)) from None


def _truncated(path: Path) -> str | None:
    """Why the file is shorter than its superblock says it is, if it is (superblock
    versions 2 and 3, the only ones an SWMR writer makes: the end-of-file address after
    the base and extension addresses). A writer killed mid-run leaves the address of its
    last superblock flush, below the file's size, so it passes."""
    with path.open("rb") as fh:
        head = fh.read(48)
    if len(head) < 12 or head[:8] != b"\x89HDF\r\n\x1a\n" or head[8] not in (2, 3):
        return None
    size_of_offsets = head[9]
    at = 12 + 2 * size_of_offsets
    if size_of_offsets not in (4, 8) or len(head) < at + size_of_offsets:
        return None
    eof = int.from_bytes(head[at : at + size_of_offsets], "little")
    size = path.stat().st_size
    return f"truncated: {size} of its {eof} bytes" if size < eof else None


def read_attrs(path: Path) -> dict[str, Any]:
    """A run file's attributes only (cheap: for re-indexing). Raises CorruptRunFile."""
    with open_for_read(path) as f:
        try:
            return {k: attr_value(v) for k, v in f.attrs.items()}
        except H5_ERRORS as exc:
            raise CorruptRunFile(path, why(exc)) from None


def read(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]], list[dict[str, Any]]]:
    """(attributes, per-tick columns, events) of a run file; the columns include the derived
    ones of a finished file (DERIVED) when it has them. Raises CorruptRunFile naming the
    file for a truncated, damaged or foreign one."""
    with open_for_read(path) as f:
        try:
            attrs = {k: attr_value(v) for k, v in f.attrs.items()}
            names = [n for n in (*PER_TICK, *PER_WIRE) if n in f or n not in OPTIONAL]
            cols = {name: f[name][:] for name in names}
            n = min(len(c) for c in cols.values())  # a kill between datasets' writes
            cols = {k: v[:n] for k, v in cols.items()}
            cols.update({name: f[name][:n] for name in (*PER_JOINT, *DERIVED, *JOINT_DERIVED) if name in f})
            events = [event_of(e) for e in f["events"][:]]
        except READ_ERRORS as exc:
            raise CorruptRunFile(path, why(exc)) from None
    return attrs, cols, events


def read_events(path: Path, first: int | None = None) -> list[dict[str, Any]]:
    """A run file's events only (the per-tick columns, ~35 kB per run second, are not read);
    with `first`, only its first that many. Read while no writer of this process has the
    closed file open to add to it (`attr_lock`: a finished run's figures, a note), whose
    lock would refuse the read. Raises CorruptRunFile as `read` does."""
    with attr_lock, open_for_read(path) as f:
        try:
            return [event_of(e) for e in f["events"][:first]]
        except READ_ERRORS as exc:
            raise CorruptRunFile(path, why(exc)) from None


def event_of(raw: bytes | str) -> dict[str, Any]:
    """One stored event. An older file's event cut at 4096 bytes is kept as its text."""
    text = raw.rstrip(b"\0").decode("utf-8", "replace") if isinstance(raw, bytes) else raw
    try:
        event = json.loads(text)
    except json.JSONDecodeError:
        return {"kind": "truncated", "text": text}
    return event if isinstance(event, dict) else {"kind": "unknown", "value": event}
