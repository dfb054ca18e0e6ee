"""The run file's writer: one run, one HDF5 file, written as it goes.

While the run goes the file is open in SWMR mode (single writer, multiple
readers) and flushed every FLUSH_S (the recorder's, 0.5 s): HDF5 then keeps the file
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

Between two flushes every batch of rows and every event also goes to the tail journal
beside the file (journal.py): a SIGKILLed server loses none of what its writer was given,
`repair` puts the journal's rows and events into the repaired file.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.errors import RunFileExists, StorageError, StorageFull
from smalab.backend.storage.runfile.journal import Journal, journal_path
from smalab.backend.storage.runfile.layout import (
    DEFAULT_MIN_FREE_MB,
    DTYPES,
    EVENT_DTYPE,
    FLUSH_OVERHEAD_BYTES,
    H5_ERRORS,
    LIBVER,
    PER_JOINT,
    PER_TICK,
    PER_WIRE,
    RESERVE_BYTES,
    attr_lock,
    columns,
    describe,
    ended,
    put_attr,
    storage_error,
)
from smalab.backend.storage.runfile.reader import event_of, read_events
from smalab.backend.storage.space import check_free

log = logging.getLogger("smalab")


class RunWriter:
    def __init__(
        self,
        path: Path,
        n_wires: int,
        attrs: dict[str, Any],
        tick0: int,
        tick_s: float,
        min_free_mb: float = DEFAULT_MIN_FREE_MB,
        n_joints: int = 0,
    ) -> None:
        self.path = path
        self.n_wires = n_wires
        self.n_joints = n_joints
        self.tick0 = tick0
        self.tick_s = tick_s
        self.min_free_mb = min_free_mb
        self.fault: StorageError | None = None  # the first storage fault, after which nothing is written
        self.dropped_rows = 0  # rows that came after the fault
        self.n = 0
        self._rows: list[NDArray[np.void]] = []
        self._events: list[bytes] = []  # not yet in the file (flushed with the rows)
        self.n_events = 0  # events in the file, whole (the first n of its `events` dataset)
        self._events_lock = threading.Lock()  # `_events` and `n_events` change together
        self._closed = False
        self._reserve = path.with_name(path.name + ".reserve")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise storage_error(path, "making its folder", exc) from None
        check_free(path.parent, min_free_mb, RESERVE_BYTES + FLUSH_OVERHEAD_BYTES)
        try:
            f = h5py.File(path, "x", libver=LIBVER, rdcc_nbytes=0)  # exclusive: never over an old run's file
        except FileExistsError:
            raise RunFileExists(path) from None
        except H5_ERRORS as exc:
            raise storage_error(path, "creating it", exc) from None
        try:
            for name in PER_TICK:
                f.create_dataset(name, (0,), maxshape=(None,), chunks=(4096,), dtype=DTYPES[name])
            for name in PER_WIRE:
                f.create_dataset(
                    name, (0, n_wires), maxshape=(None, n_wires), chunks=(4096, n_wires), dtype=DTYPES[name]
                )
            for name in PER_JOINT if n_joints else ():
                f.create_dataset(
                    name,
                    (0, n_joints),
                    maxshape=(None, n_joints),
                    chunks=(4096, n_joints),
                    dtype=DTYPES[name],
                )
            f.create_dataset("events", (0,), maxshape=(None,), chunks=(64,), dtype=EVENT_DTYPE)
            for key, value in attrs.items():
                put_attr(f, key, value)
            f.attrs["state"] = "running"
            describe(f, n_wires, attrs)
            f.attrs["tick0"], f.attrs["tick_s"] = tick0, tick_s  # a repair's clock for its last row
            f.swmr_mode = True
            self._reserve.write_bytes(bytes(RESERVE_BYTES))
            self._journal = Journal(path, tick0, tick_s, n_joints)
        except H5_ERRORS as exc:
            with contextlib.suppress(*H5_ERRORS):
                f.close()
            self._reserve.unlink(missing_ok=True)
            journal_path(path).unlink(missing_ok=True)
            raise storage_error(path, "setting it up", exc) from None
        self._f = f

    @property
    def row_bytes(self) -> int:
        """Bytes one tick takes in the file (before chunk overhead)."""
        return (
            sum(np.dtype(DTYPES[n]).itemsize for n in PER_TICK)
            + self.n_wires * sum(np.dtype(DTYPES[n]).itemsize for n in PER_WIRE)
            + self.n_joints * sum(np.dtype(DTYPES[n]).itemsize for n in PER_JOINT)
        )

    def append(self, rows: NDArray[np.void]) -> None:
        """Rows for the next flush, in the journal at once. Raises StorageError (the journal
        could not be written: the file is then closed as at any fault)."""
        if not len(rows):
            return
        if self.fault is not None or self._closed:
            self.dropped_rows += len(rows)
            return
        self._rows.append(rows)
        try:
            self._journal.rows(rows)
        except OSError as exc:
            self._fail(storage_error(self.path, "writing its journal", exc))

    def event(self, event: dict[str, Any]) -> None:
        """An event for the next flush, in the journal at once. Raises StorageError as append does."""
        if self.fault is not None or self._closed:
            return
        text = json.dumps(event, default=str).encode()
        failed: OSError | None = None
        with self._events_lock:  # its index in the journal: the events before it, file's and buffer's
            self._events.append(text)
            try:
                self._journal.event(self.n_events + len(self._events) - 1, text)
            except OSError as exc:
                failed = exc
        if failed is not None:
            self._fail(storage_error(self.path, "writing its journal", failed))

    def events(self) -> list[dict[str, Any]]:
        """Every event of the run so far, in order: the `n_events` its file holds and those
        buffered for the next flush. One snapshot of both under the lock a flush commits under:
        an event being flushed while this reads is counted once, from the buffer (the file's
        copy past `n_events` is not read) or, once committed, from the file."""
        with self._events_lock:
            n, pending = self.n_events, list(self._events)
        stored = read_events(self.path, n) if n else []
        return stored + [event_of(e) for e in pending]

    def flush(self) -> None:
        """Write what is buffered. Raises StorageFull (below the free-space margin, or the disk
        full) or StorageError once, at the first fault; the file is then closed, readable and
        marked incomplete, and later calls do nothing."""
        if self.fault is not None or self._closed:
            return
        need = sum(len(r) for r in self._rows) * self.row_bytes + sum(len(e) + 64 for e in self._events)
        try:
            check_free(self.path.parent, self.min_free_mb, need + FLUSH_OVERHEAD_BYTES)
        except StorageFull as exc:
            self._fail(StorageFull(f"run file {self.path}: {exc}; recording stopped"))
        except OSError as exc:
            self._fail(storage_error(self.path, "checking free space", exc))
        try:
            self._write()
        except H5_ERRORS as exc:
            self._fail(storage_error(self.path, "writing", exc))

    def _write(self) -> None:
        f = self._f
        if self._rows:
            rows = np.concatenate(self._rows)
            self._rows = []
            k = len(rows)
            for name, data in columns(rows, self.tick0, self.tick_s, self.n_joints).items():
                ds = f[name]
                ds.resize(self.n + k, axis=0)
                ds[self.n : self.n + k] = data
            self.n += k
        with self._events_lock:
            texts = list(self._events)  # an event added while these are written waits its turn
        if texts:
            ds = f["events"]
            n0 = ds.shape[0]
            ds.resize((n0 + len(texts),))
            ds[n0:] = np.array([e.decode() for e in texts], dtype=EVENT_DTYPE)
        f.flush()
        with self._events_lock:  # in the file, flushed: now counted from it, not the buffer
            del self._events[: len(texts)]
            self.n_events += len(texts)
            self._journal.clear()  # all in the file now, but for events that came during the write
            for i, text in enumerate(self._events):
                self._journal.event(self.n_events + i, text)

    def _fail(self, fault: StorageError) -> None:
        """Stop writing: drop the buffer, close the file (the reserve freed first, so libhdf5
        has room to), mark it incomplete, and raise the fault."""
        self.fault = fault
        self.dropped_rows += sum(len(r) for r in self._rows)
        self._rows = []
        with self._events_lock:
            self._events = []
        self._reserve.unlink(missing_ok=True)
        with contextlib.suppress(OSError):
            self._journal.close()  # what it held is dropped with the buffer
        try:
            self._f.close()
        except H5_ERRORS as exc:
            log.error("run file %s: could not be closed after %s: %s", self.path, fault, exc)
        self._closed = True
        try:
            self._set_attrs({"state": "incomplete", "reason": str(fault)})
        except StorageError as exc:
            log.error("%s", exc)
        raise fault

    def _set_attrs(self, attrs: dict[str, Any]) -> None:
        try:
            with attr_lock, h5py.File(self.path, "a", libver=LIBVER) as f:
                for key, value in attrs.items():
                    put_attr(f, key, value)
                ended(f)
        except H5_ERRORS as exc:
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
            except H5_ERRORS as exc:
                self._reserve.unlink(missing_ok=True)
                raised = raised or storage_error(self.path, "closing", exc)
        self._reserve.unlink(missing_ok=True)
        with contextlib.suppress(OSError):
            self._journal.close()  # every row is in the closed file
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
