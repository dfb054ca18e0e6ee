"""Events added to a finished run file (the operator's notes), with no chance of losing the run.

HDF5 has no journal: a process killed while it writes a file in place can leave that file
unreadable, and a finished run's file is the only copy of its data. So an event is never
written into the file itself: the file is copied beside it (`<name>.note`), the copy gets the
event, is fsynced, and replaces the file in one `os.replace` (atomic on POSIX), then the folder
is fsynced. A kill at any moment leaves either the old file or the new one, whole; a left-over
copy is only ever a `.note` file, never the run's. While a run records, its notes go through
its writer instead (`RunWriter.event`, flushed with its rows).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from smalab.backend.storage import runfile
from smalab.backend.storage.errors import CorruptRunFile


def remove_stale_copies(runs: Path) -> list[Path]:
    """The `.note` copies a process killed mid-note left (the run files beside them are whole:
    a copy replaces its file only when complete). Called when the storage folder opens."""
    stale = sorted(runs.glob("run-*.h5.note")) if runs.is_dir() else []
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def append_events(path: Path, events: list[dict[str, Any]]) -> None:
    """Add `events` (JSON objects) to the `events` dataset of the closed run file at `path`,
    atomically (see the module doc). Raises CorruptRunFile when it is not a readable run file,
    StorageError (StorageFull for no space) when the copy cannot be made or written."""
    if not path.exists():
        raise CorruptRunFile(path, "the file is missing")
    tmp = path.with_name(path.name + ".note")
    with runfile.attr_lock:  # one writer of a closed run file at a time (figures, metadata)
        try:
            shutil.copyfile(path, tmp)
            _append(tmp, events)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
            _fsync_dir(path.parent)
        except CorruptRunFile:
            raise
        except (OSError, RuntimeError, ValueError, KeyError, TypeError) as exc:
            raise runfile.storage_error(path, "adding a note", exc) from None
        finally:
            tmp.unlink(missing_ok=True)


def _append(copy: Path, events: list[dict[str, Any]]) -> None:
    try:
        f = h5py.File(copy, "a", libver=runfile.LIBVER)
    except OSError as exc:
        raise CorruptRunFile(copy, f"it cannot be opened to add to: {exc}") from None
    with f:
        if "events" not in f:
            raise CorruptRunFile(copy, "it has no events dataset")
        ds = f["events"]
        texts = [json.dumps(e, default=str) for e in events]
        n0 = ds.shape[0]
        ds.resize((n0 + len(texts),))
        if ds.dtype.kind == "S":  # an older file's fixed-length events
            ds[n0:] = np.array([t.encode() for t in texts], dtype=ds.dtype)
        else:
            ds[n0:] = np.array(texts, dtype=runfile.EVENT_DTYPE)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def last_run_time(path: Path) -> float | None:
    """The run time (s) of the last row a run file holds, None when it has none."""
    with runfile.open_for_read(path) as f:
        try:
            n = f["t_s"].shape[0]
            return float(f["t_s"][n - 1]) if n else None
        except (OSError, RuntimeError, ValueError, KeyError) as exc:
            raise CorruptRunFile(path, str(exc)) from None
