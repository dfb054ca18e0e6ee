"""One run, one HDF5 file, written as it goes.

While the run goes the file is open in SWMR mode (single writer, multiple
readers) and flushed at least once a second: HDF5 then keeps the file
readable whatever moment the process dies at (checked by SIGKILLing a
writer 40 times: 40 readable files). SWMR allows no new objects once on, so
every dataset and attribute is made first; the final state and figures are
written after the SWMR file is closed. A file left by a killed server opens
only in SWMR read mode; `repair` copies it to a plain file marked incomplete.

A file is created exclusively: an existing file of that name is never
overwritten (`RunFileExists`).

Disk full. libhdf5 does not survive ENOSPC: a flush that fails half-way leaves
its metadata cache dirty, every later flush or close fails again, and the
process segfaults when the library shuts down (measured on an 8 MB tmpfs:
`RuntimeError: Unable to synchronously flush file (... errno = 28 ...)`, then
SIGSEGV at exit). So the writer never lets it get there: before each flush it
checks the free space against the margin (`min_free_mb`) and, below it, stops
writing, closes the file (readable, `state` "incomplete") and raises
`StorageFull`. For a disk filled by someone else between two checks it keeps a
reserve file (`<run file>.reserve`, RESERVE_BYTES) while it records: on a
failed write it deletes the reserve first, which gives libhdf5 the room to
close the file cleanly (same tmpfs: closed, readable, no crash).

Every fault comes out as `StorageError` (`StorageFull` for no space), never
as a bare h5py/OS error; after a fault the writer drops further rows
(`dropped_rows`) and `close` still writes the final attributes if it can.

Layout: per-tick datasets (chunked, growing) `tick`, `t_s` (run time),
`t_traj_s`, `T_meas_C`, `T_true_C`, `T_ref_C`, `width_ms`, `switch`,
`encoder_counts` (shape (n, wires) where per wire); `events` (JSON strings);
attributes `run_id`, `version`, `state`, `config`, `gains`, `trajectory`,
`controller`, `seed`, `created`, later `start_s`, `reason`, `metrics`.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.errors import CorruptRunFile, RunFileExists, StorageError, StorageFull
from smalab.backend.storage.space import check_free

log = logging.getLogger("smalab")

EVENT_DTYPE = "S4096"
PER_TICK = ("tick", "t_s", "t_traj_s")
PER_WIRE = ("T_meas_C", "T_true_C", "T_ref_C", "width_ms", "switch", "encoder_counts")
DTYPES = {
    "tick": "<u8",
    "t_s": "<f8",
    "t_traj_s": "<f8",
    "T_meas_C": "<f8",
    "T_true_C": "<f8",
    "T_ref_C": "<f8",
    "width_ms": "<f4",
    "switch": "u1",
    "encoder_counts": "<i8",
}
DEFAULT_MIN_FREE_MB = 64.0  # Settings.storage_min_free_mb's default
RESERVE_BYTES = 2 * 1024 * 1024  # freed on a failed write so libhdf5 can close the file
FLUSH_OVERHEAD_BYTES = 256 * 1024  # chunk index and metadata a flush may add, beyond the data


_H5_ERRORS: tuple[type[Exception], ...] = (OSError, RuntimeError, ValueError, KeyError, TypeError)
_READ_ERRORS: tuple[type[Exception], ...] = (*_H5_ERRORS, json.JSONDecodeError, UnicodeDecodeError)


def _errors() -> tuple[type[Exception], ...]:
    """What h5py and the OS raise for a failed write or read."""
    return _H5_ERRORS


def storage_error(path: Path, action: str, exc: BaseException) -> StorageError:
    """An h5py/OS error as a StorageError naming the file (StorageFull for no space)."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    full = "errno = 28" in str(exc) or "No space left" in str(exc)  # h5py's text for ENOSPC
    if getattr(exc, "errno", None) == errno.ENOSPC or full:
        return StorageFull(f"run file {path}: the disk is full ({action})")
    return StorageError(f"run file {path}: {action} failed: {text}")


class RunWriter:
    def __init__(
        self,
        path: Path,
        n_wires: int,
        attrs: dict[str, Any],
        tick0: int,
        tick_s: float,
        min_free_mb: float = DEFAULT_MIN_FREE_MB,
    ) -> None:
        self.path = path
        self.n_wires = n_wires
        self.tick0 = tick0
        self.tick_s = tick_s
        self.min_free_mb = min_free_mb
        self.fault: StorageError | None = None  # the first storage fault, after which nothing is written
        self.dropped_rows = 0  # rows that came after the fault
        self.n = 0
        self._rows: list[NDArray[np.void]] = []
        self._events: list[bytes] = []
        self._closed = False
        self._reserve = path.with_name(path.name + ".reserve")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise storage_error(path, "making its folder", exc) from None
        check_free(path.parent, min_free_mb, RESERVE_BYTES + FLUSH_OVERHEAD_BYTES)
        try:
            f = h5py.File(
                path, "x", libver="latest", rdcc_nbytes=0
            )  # exclusive: never over an old run's file
        except FileExistsError:
            raise RunFileExists(path) from None
        except _errors() as exc:
            raise storage_error(path, "creating it", exc) from None
        try:
            for name in PER_TICK:
                f.create_dataset(name, (0,), maxshape=(None,), chunks=(4096,), dtype=DTYPES[name])
            for name in PER_WIRE:
                f.create_dataset(
                    name, (0, n_wires), maxshape=(None, n_wires), chunks=(4096, n_wires), dtype=DTYPES[name]
                )
            f.create_dataset("events", (0,), maxshape=(None,), chunks=(64,), dtype=EVENT_DTYPE)
            for key, value in attrs.items():
                _put_attr(f, key, value)
            f.attrs["state"] = "running"
            f.swmr_mode = True
            self._reserve.write_bytes(bytes(RESERVE_BYTES))
        except _errors() as exc:
            with contextlib.suppress(*_errors()):
                f.close()
            self._reserve.unlink(missing_ok=True)
            raise storage_error(path, "setting it up", exc) from None
        self._f = f

    @property
    def row_bytes(self) -> int:
        """Bytes one tick takes in the file (before chunk overhead)."""
        return sum(np.dtype(DTYPES[n]).itemsize for n in PER_TICK) + self.n_wires * sum(
            np.dtype(DTYPES[n]).itemsize for n in PER_WIRE
        )

    def append(self, rows: NDArray[np.void]) -> None:
        if not len(rows):
            return
        if self.fault is not None or self._closed:
            self.dropped_rows += len(rows)
            return
        self._rows.append(rows)

    def event(self, event: dict[str, Any]) -> None:
        if self.fault is not None or self._closed:
            return
        text = json.dumps(event, default=str).encode()
        self._events.append(text[:4096])

    def flush(self) -> None:
        """Write what is buffered. Raises StorageFull (below the free-space margin, or the disk
        full) or StorageError once, at the first fault; the file is then closed, readable and
        marked incomplete, and later calls do nothing."""
        if self.fault is not None or self._closed:
            return
        need = sum(len(r) for r in self._rows) * self.row_bytes + len(self._events) * 4096
        try:
            check_free(self.path.parent, self.min_free_mb, need + FLUSH_OVERHEAD_BYTES)
        except StorageFull as exc:
            self._fail(StorageFull(f"run file {self.path}: {exc}; recording stopped"))
        except OSError as exc:
            self._fail(storage_error(self.path, "checking free space", exc))
        try:
            self._write()
        except _errors() as exc:
            self._fail(storage_error(self.path, "writing", exc))

    def _write(self) -> None:
        f = self._f
        if self._rows:
            rows = np.concatenate(self._rows)
            self._rows = []
            k = len(rows)
            cols: dict[str, NDArray[Any]] = {
                "tick": rows["tick"],
                "t_s": (rows["tick"].astype(np.float64) - self.tick0) * self.tick_s,
                "t_traj_s": rows["t_traj_s"],
            }
            for name in PER_WIRE:
                cols[name] = rows[name]
            for name, data in cols.items():
                ds = f[name]
                ds.resize(self.n + k, axis=0)
                ds[self.n : self.n + k] = data
            self.n += k
        if self._events:
            ds = f["events"]
            n0 = ds.shape[0]
            ds.resize((n0 + len(self._events),))
            ds[n0:] = np.array(self._events, dtype=EVENT_DTYPE)
            self._events = []
        f.flush()

    def _fail(self, fault: StorageError) -> None:
        """Stop writing: drop the buffer, close the file (the reserve freed first, so libhdf5
        has room to), mark it incomplete, and raise the fault."""
        self.fault = fault
        self.dropped_rows += sum(len(r) for r in self._rows)
        self._rows, self._events = [], []
        self._reserve.unlink(missing_ok=True)
        try:
            self._f.close()
        except _errors() as exc:
            log.error("run file %s: could not be closed after %s: %s", self.path, fault, exc)
        self._closed = True
        try:
            self._set_attrs({"state": "incomplete", "reason": str(fault)})
        except StorageError as exc:
            log.error("%s", exc)
        raise fault

    def _set_attrs(self, attrs: dict[str, Any]) -> None:
        try:
            with h5py.File(self.path, "a") as f:
                for key, value in attrs.items():
                    _put_attr(f, key, value)
        except _errors() as exc:
            raise storage_error(self.path, "writing its final attributes", exc) from None

    def close(self, final_attrs: dict[str, Any]) -> None:
        """Flush, close, and write the final attributes (state, reason, figures). After a storage
        fault the final attributes are still written if there is room, with the fault as
        `storage_fault`. Raises the StorageError of a fault that first happens here (not one
        that flush has already raised)."""
        if self._closed and self.fault is None:
            return
        reported = self.fault  # a fault flush already raised is not raised again
        raised: StorageError | None = None
        try:
            self.flush()
        except StorageError as exc:
            raised = exc
        if not self._closed:
            self._closed = True
            try:
                self._f.close()
            except _errors() as exc:
                self._reserve.unlink(missing_ok=True)
                raised = raised or storage_error(self.path, "closing", exc)
        self._reserve.unlink(missing_ok=True)
        attrs = dict(final_attrs)
        if self.fault is not None:
            attrs["storage_fault"] = str(self.fault)
        try:
            self._set_attrs(attrs)
        except StorageError as exc:
            if reported is None:
                raised = raised or exc
            else:
                log.error("%s (after %s)", exc, reported)
        if raised is not None:
            raise raised


def open_for_read(path: Path) -> h5py.File:
    """A finished file opens plainly; one left mid-write by a killed server in SWMR mode.
    Raises CorruptRunFile naming the file when neither works."""
    if not path.exists():
        raise CorruptRunFile(path, "the file is missing")
    try:
        return h5py.File(path, "r")
    except OSError:
        pass
    try:
        return h5py.File(path, "r", libver="latest", swmr=True)
    except _errors() as exc:
        raise CorruptRunFile(path, _why(exc)) from None


def _why(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _attr(value: Any) -> Any:
    """An HDF5 attribute as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _put_attr(f: h5py.File, key: str, value: Any) -> None:
    f.attrs[key] = value if isinstance(value, str | int | float) else json.dumps(value)


def read_attrs(path: Path) -> dict[str, Any]:
    """A run file's attributes only (cheap: for re-indexing). Raises CorruptRunFile."""
    with open_for_read(path) as f:
        try:
            return {k: _attr(v) for k, v in f.attrs.items()}
        except _errors() as exc:
            raise CorruptRunFile(path, _why(exc)) from None


def read(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]], list[dict[str, Any]]]:
    """(attributes, per-tick columns, events) of a run file. Raises CorruptRunFile naming the
    file for a truncated, damaged or foreign one."""
    with open_for_read(path) as f:
        try:
            attrs = {k: _attr(v) for k, v in f.attrs.items()}
            cols = {name: f[name][:] for name in (*PER_TICK, *PER_WIRE)}
            n = min(len(c) for c in cols.values())  # a kill between datasets' writes
            cols = {k: v[:n] for k, v in cols.items()}
            events = [json.loads(e.rstrip(b"\0")) for e in f["events"][:]]
        except _READ_ERRORS as exc:
            raise CorruptRunFile(path, _why(exc)) from None
    return attrs, cols, events


def write_plain(
    target: Path | BinaryIO,
    attrs: dict[str, Any],
    cols: dict[str, NDArray[Any]],
    events: list[dict[str, Any]],
) -> None:
    """A finished (non-SWMR) run file with these contents, to a path or a buffer."""
    try:
        with h5py.File(target, "w") as f:
            for name, data in cols.items():
                f.create_dataset(name, data=data, maxshape=(None, *data.shape[1:]), chunks=True)
            f.create_dataset(
                "events", data=np.array([json.dumps(e).encode() for e in events], dtype=EVENT_DTYPE)
            )
            for key, value in attrs.items():
                _put_attr(f, key, value)
    except _errors() as exc:
        where = target if isinstance(target, Path) else Path("<buffer>")
        raise storage_error(where, "writing a copy", exc) from None


def repair(path: Path, final_attrs: dict[str, Any]) -> None:
    """Rewrite a file left by a killed writer as a plain, finished one (atomically).
    Raises CorruptRunFile (unreadable) or StorageError (no room for the copy); the file
    is left as it was then."""
    attrs, cols, events = read(path)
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


def set_attrs(path: Path, attrs: dict[str, Any]) -> None:
    """Add attributes to a finished (closed) run file, e.g. its figures."""
    try:
        with h5py.File(path, "a") as f:
            for key, value in attrs.items():
                _put_attr(f, key, value)
    except (OSError, RuntimeError, ValueError) as exc:
        raise storage_error(path, "adding its figures", exc) from None
