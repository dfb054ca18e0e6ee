"""The tail journal: what a run's writer has been given since its file's last flush.

An SWMR flush after every pump batch (50 a second) took 2.2-3.0 ms of CPU each, 11-15 %
of a core on this 2-core machine (`python -m benchmarks.flush_cost`, docs/data.md), so the
file is still flushed every 0.5 s and the rows and events in between go to this journal,
`<run file>.journal`, beside it: one `os.write` per batch (a few µs), which is in the page
cache as soon as it returns and so survives the process being SIGKILLed (not a power cut:
nothing is fsynced). Each flush truncates it back to its header. `repair` replays it into
the repaired file; a closed run's journal is deleted.

Records, appended: one kind byte, the payload's length (u4, little-endian), the CRC-32
(zlib's) of the kind byte and the payload (u4), the payload.
    H  JSON {"tick0", "tick_s", "n_joints"}: once, first (kept by a truncation)
    D  JSON, the numpy dtype of the row records that follow (the ring's rows)
    R  rows, that dtype's bytes
    E  u4 the event's index among the run's events, then its JSON text
A record cut short (the disk full mid-write) or failing its CRC (garbled bytes: they would
otherwise parse as rows, ticks up to 9e18) ends the replay: what came before it counts.
A header or D record that does not parse (bad JSON, UTF-8, keys or dtype) makes the
whole journal unreadable (`JournalUnreadable`): the repair goes on without it.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

_HEAD = struct.Struct("<cII")  # kind, payload length, CRC-32 of kind and payload
_INDEX = struct.Struct("<I")


def journal_path(run_file: Path) -> Path:
    return run_file.with_name(run_file.name + ".journal")


class JournalUnreadable(ValueError):
    """A journal whose header or dtype record does not parse: not one to replay."""


def _crc(kind: bytes, payload: bytes) -> int:
    return zlib.crc32(payload, zlib.crc32(kind))


def _record(kind: bytes, payload: bytes) -> bytes:
    return _HEAD.pack(kind, len(payload), _crc(kind, payload)) + payload


def _dtype_json(dtype: np.dtype[Any]) -> bytes:
    return json.dumps(dtype.descr).encode()


def _dtype_of(payload: bytes) -> np.dtype[Any]:
    descr = json.loads(payload)
    return np.dtype([tuple(d[:2]) + ((tuple(d[2]),) if len(d) > 2 else ()) for d in descr])


class Journal:
    """The writer's side: created with its run file, appended per batch, cleared per flush.
    Raises OSError (the writer turns it into a StorageError)."""

    def __init__(self, run_file: Path, tick0: int, tick_s: float, n_joints: int) -> None:
        self.path = journal_path(run_file)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        header = json.dumps({"tick0": tick0, "tick_s": tick_s, "n_joints": n_joints}).encode()
        self._header_bytes = os.write(self._fd, _record(b"H", header))
        self._dtype: np.dtype[Any] | None = None  # of the last D record since the header

    def rows(self, rows: NDArray[np.void]) -> None:
        data = b""
        if rows.dtype != self._dtype:
            data += _record(b"D", _dtype_json(rows.dtype))
        data += _record(b"R", np.ascontiguousarray(rows).tobytes())
        os.write(self._fd, data)
        self._dtype = rows.dtype

    def event(self, index: int, text: bytes) -> None:
        os.write(self._fd, _record(b"E", _INDEX.pack(index) + text))

    def clear(self) -> None:
        """Everything so far is in the run file (flushed): back to the header alone."""
        os.ftruncate(self._fd, self._header_bytes)
        self._dtype = None

    def close(self) -> None:
        """Close and delete it (the run file has everything, or its rows were dropped)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
        self.path.unlink(missing_ok=True)


@dataclass
class Tail:
    """A journal read back: its header, its rows (the ring's dtype) and its events by index."""

    tick0: int
    tick_s: float
    n_joints: int
    rows: list[NDArray[np.void]] = field(default_factory=list)
    events: list[tuple[int, str]] = field(default_factory=list)


def read_tail(path: Path) -> Tail | None:
    """The journal at `path` (None: no journal, or an empty one). Raises OSError (a
    directory, say) or JournalUnreadable (no good header, or a header or D record that
    does not parse)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    tail: Tail | None = None
    dtype: np.dtype[Any] | None = None
    at = 0
    while at + _HEAD.size <= len(data):
        kind, n, crc = _HEAD.unpack_from(data, at)
        payload = data[at + _HEAD.size : at + _HEAD.size + n]
        if len(payload) < n or _crc(kind, payload) != crc:
            break  # cut short, or garbled
        at += _HEAD.size + n
        if kind == b"H":
            tail = _header(payload)
        elif tail is None:
            break  # no header: not a journal of ours
        elif kind == b"D":
            dtype = _dtype_record(payload)
        elif kind == b"R" and dtype is not None and n % dtype.itemsize == 0:
            tail.rows.append(np.frombuffer(payload, dtype=dtype).copy())
        elif kind == b"E" and n >= _INDEX.size:
            (index,) = _INDEX.unpack_from(payload)
            tail.events.append((index, payload[_INDEX.size :].decode("utf-8", "replace")))
    if tail is None and data:
        raise JournalUnreadable("no whole header record with a good CRC (garbled, or an older format)")
    return tail


def _header(payload: bytes) -> Tail:
    try:
        head = json.loads(payload)
        return Tail(int(head["tick0"]), float(head["tick_s"]), int(head["n_joints"]))
    except (ValueError, KeyError, TypeError) as exc:  # JSON and UTF-8 errors are ValueErrors
        raise JournalUnreadable(f"its header does not parse ({type(exc).__name__}: {exc})") from None


def _dtype_record(payload: bytes) -> np.dtype[Any]:
    try:
        dtype = _dtype_of(payload)
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        raise JournalUnreadable(f"a row type does not parse ({type(exc).__name__}: {exc})") from None
    if dtype.names is None or "tick" not in dtype.names or dtype.itemsize == 0:
        raise JournalUnreadable(f"a row type has no tick: {dtype}")
    return dtype
