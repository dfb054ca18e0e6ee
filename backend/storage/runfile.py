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

Layout (docs/data.md has it in full): per-tick datasets (chunked, growing) `tick`,
`t_s` (run time), `wall_s` (the wall clock of each tick), `t_traj_s`, `T_meas_C`,
`T_true_C`, `T_ref_C`, `width_ms`, `switch`, `encoder_counts` ((n, wires) where per
wire), `wire` (the wire numbers); `events` (JSON, variable-length UTF-8 strings);
every dataset with a `units` attribute. NeXus groups `/entry` (NXentry) and
`/entry/data` (NXdata: signal T_meas_C, axes t_s and wire; hard links to the same
datasets, nothing copied), so h5web and silx plot a run as it is. Written when the run
finishes (not on the pump's path): the derived columns `strain_model`,
`strain_measured`, `stress_MPa`, `stress_sd_MPa`, and `/entry/end_time`. Attributes
`run_id`, `uuid`, `start_time` (ISO-8601 with zone), `versions`, `metadata`, `version`,
`state`, `config`, `gains`, `trajectory`, `controller`, `seed`, `created`, later
`start_s`, `reason`, `metrics`. The file format is bounded to HDF5 1.10's (`LIBVER`),
so HDF5 1.10 and later read it. Older files (no wall_s, units, NeXus groups or derived
columns; events as fixed `S4096`) read the same way.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import threading
import time
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.errors import CorruptRunFile, RunFileExists, StorageError, StorageFull
from smalab.backend.storage.provenance import iso_time
from smalab.backend.storage.space import check_free

log = logging.getLogger("smalab")

EVENT_DTYPE = h5py.string_dtype("utf-8")  # variable length: a long event is kept whole
OLD_EVENT_DTYPE = "S4096"  # files before layout 2 cut events at 4096 bytes
LAYOUT = 2  # the `layout` attribute: 2 adds wall_s, units, NeXus groups, derived columns
LIBVER = ("v110", "v110")  # HDF5 1.10's file format: SWMR needs >= 1.10; 1.10 readers open it
PER_TICK = ("tick", "t_s", "wall_s", "t_traj_s")
OPTIONAL = ("wall_s",)  # per-tick datasets older files lack
PER_WIRE = ("T_meas_C", "T_true_C", "T_ref_C", "width_ms", "switch", "encoder_counts")
DERIVED = ("strain_model", "strain_measured", "stress_MPa", "stress_sd_MPa")  # written at the end
# A rig with joints (a rig file's [[joint]]): (n, joints) per tick, and derived at the end.
PER_JOINT = ("joint_counts",)
JOINT_DERIVED = ("angle_deg", "angle_ref_deg", "moment_Nmm", "moment_u_Nmm")
DTYPES = {
    "tick": "<u8",
    "t_s": "<f8",
    "wall_s": "<f8",
    "t_traj_s": "<f8",
    "T_meas_C": "<f8",
    "T_true_C": "<f8",
    "T_ref_C": "<f8",
    "width_ms": "<f4",
    "switch": "u1",
    "encoder_counts": "<i8",
    "joint_counts": "<i8",
}
# (units, long name) of every dataset; units as UDUNITS/pint spell them ("1": dimensionless).
DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "tick": ("1", "loop tick number since the loop started"),
    "t_s": ("s", "run time at the tick's start"),
    "wall_s": ("s", "wall clock at the tick, seconds since 1970-01-01T00:00:00Z (UNIX time)"),
    "t_traj_s": ("s", "the trajectory's clock (negative while preheating)"),
    "T_meas_C": ("degC", "measured wire temperature (RTD)"),
    "T_true_C": ("degC", "the simulated rig's true wire temperature (NaN on hardware)"),
    "T_ref_C": ("degC", "reference temperature (NaN: wire held off)"),
    "width_ms": ("ms", "pulse width of the PWM period in force"),
    "switch": ("1", "heating switch closed (1) or open (0)"),
    "encoder_counts": ("counts", "encoder angle, counts after quadrature decoding"),
    "wire": ("1", "wire number on the supply"),
    "joint_counts": ("counts", "each joint's angle sensor, counts (the rig file's counts_per_deg)"),
    "angle_deg": ("degree", "each joint's measured angle, toward its wire a positive"),
    "angle_ref_deg": ("degree", "each joint's reference angle (NaN: no joint trajectory)"),
    "moment_Nmm": (
        "N mm",
        "each joint's external moment estimated from the wires' temperatures and its angle",
    ),
    "moment_u_Nmm": ("N mm", "1 sd of moment_Nmm (the RTD noise and the encoder's quantum)"),
    "strain_model": ("1", "the constitutive model's strain at the measured temperature (Eqs. 3-6)"),
    "strain_measured": ("1", "strain from the encoder's angle (Eqs. 2, 1)"),
    "stress_MPa": ("MPa", "force sensing: stress from encoder strain and temperature, period means (Eq. 3)"),
    "stress_sd_MPa": ("MPa", "1 sd of stress_MPa"),
    "events": ("", "the loop's events as JSON objects"),
}
DEFAULT_MIN_FREE_MB = 64.0  # Settings.storage_min_free_mb's default
RESERVE_BYTES = 2 * 1024 * 1024  # freed on a failed write so libhdf5 can close the file
FLUSH_OVERHEAD_BYTES = 256 * 1024  # chunk index and metadata a flush may add, beyond the data
# One writer at a time reopens a closed file to add to it (the finisher's figures and derived
# columns, a metadata edit): two handles writing one file's metadata would race.
_attr_lock = threading.Lock()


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
        except _errors() as exc:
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
                _put_attr(f, key, value)
            f.attrs["state"] = "running"
            _describe(f, n_wires, attrs)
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
        return (
            sum(np.dtype(DTYPES[n]).itemsize for n in PER_TICK)
            + self.n_wires * sum(np.dtype(DTYPES[n]).itemsize for n in PER_WIRE)
            + self.n_joints * sum(np.dtype(DTYPES[n]).itemsize for n in PER_JOINT)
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
        with self._events_lock:
            self._events.append(text)

    def events(self) -> list[dict[str, Any]]:
        """Every event of the run so far, in order: the `n_events` its file holds and those
        buffered for the next flush. One snapshot of both under the lock a flush commits under:
        an event being flushed while this reads is counted once, from the buffer (the file's
        copy past `n_events` is not read) or, once committed, from the file."""
        with self._events_lock:
            n, pending = self.n_events, list(self._events)
        stored = read_events(self.path, n) if n else []
        return stored + [_event(e) for e in pending]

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
        except _errors() as exc:
            self._fail(storage_error(self.path, "writing", exc))

    def _write(self) -> None:
        f = self._f
        if self._rows:
            rows = np.concatenate(self._rows)
            self._rows = []
            k = len(rows)
            names = rows.dtype.names or ()
            cols: dict[str, NDArray[Any]] = {
                "tick": rows["tick"],
                "t_s": (rows["tick"].astype(np.float64) - self.tick0) * self.tick_s,
                "wall_s": rows["wall_s"] if "wall_s" in names else np.full(k, np.nan),
                "t_traj_s": rows["t_traj_s"],
            }
            for name in PER_WIRE:
                cols[name] = rows[name]
            for name in PER_JOINT if self.n_joints else ():
                cols[name] = rows[name] if name in names else np.zeros((k, self.n_joints), dtype="<i8")
            for name, data in cols.items():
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

    def _fail(self, fault: StorageError) -> None:
        """Stop writing: drop the buffer, close the file (the reserve freed first, so libhdf5
        has room to), mark it incomplete, and raise the fault."""
        self.fault = fault
        self.dropped_rows += sum(len(r) for r in self._rows)
        self._rows = []
        with self._events_lock:
            self._events = []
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
            with _attr_lock, h5py.File(self.path, "a", libver=LIBVER) as f:
                for key, value in attrs.items():
                    _put_attr(f, key, value)
                _ended(f)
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
    except OSError as exc:
        if "already open for write" not in str(exc):  # libhdf5's words for the SWMR writer's flag
            raise CorruptRunFile(path, _why(exc)) from None
    # Only a file a killed writer left flagged is opened as an SWMR reader: on a truncated
    # file that reader retries its metadata reads without end, holding h5py's global lock
    # (every other file of the server then waits). Seen: a finished file cut to 100 kB.
    short = _truncated(path)
    if short:
        raise CorruptRunFile(path, short)
    try:
        return h5py.File(path, "r", libver="latest", swmr=True)
    except _errors() as exc:
        raise CorruptRunFile(path, _why(exc)) from None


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
    """(attributes, per-tick columns, events) of a run file; the columns include the derived
    ones of a finished file (DERIVED) when it has them. Raises CorruptRunFile naming the
    file for a truncated, damaged or foreign one."""
    with open_for_read(path) as f:
        try:
            attrs = {k: _attr(v) for k, v in f.attrs.items()}
            names = [n for n in (*PER_TICK, *PER_WIRE) if n in f or n not in OPTIONAL]
            cols = {name: f[name][:] for name in names}
            n = min(len(c) for c in cols.values())  # a kill between datasets' writes
            cols = {k: v[:n] for k, v in cols.items()}
            cols.update({name: f[name][:n] for name in (*PER_JOINT, *DERIVED, *JOINT_DERIVED) if name in f})
            events = [_event(e) for e in f["events"][:]]
        except _READ_ERRORS as exc:
            raise CorruptRunFile(path, _why(exc)) from None
    return attrs, cols, events


def read_events(path: Path, first: int | None = None) -> list[dict[str, Any]]:
    """A run file's events only (the per-tick columns, ~35 kB per run second, are not read);
    with `first`, only its first that many. Read while no writer of this process has the
    closed file open to add to it (`_attr_lock`: a finished run's figures, a note), whose
    lock would refuse the read. Raises CorruptRunFile as `read` does."""
    with _attr_lock, open_for_read(path) as f:
        try:
            return [_event(e) for e in f["events"][:first]]
        except _READ_ERRORS as exc:
            raise CorruptRunFile(path, _why(exc)) from None


def _event(raw: bytes | str) -> dict[str, Any]:
    """One stored event. An older file's event cut at 4096 bytes is kept as its text."""
    text = raw.rstrip(b"\0").decode("utf-8", "replace") if isinstance(raw, bytes) else raw
    try:
        event = json.loads(text)
    except json.JSONDecodeError:
        return {"kind": "truncated", "text": text}
    return event if isinstance(event, dict) else {"kind": "unknown", "value": event}


def write_plain(
    target: Path | BinaryIO,
    attrs: dict[str, Any],
    cols: dict[str, NDArray[Any]],
    events: list[dict[str, Any]],
) -> None:
    """A finished (non-SWMR) run file with these contents, to a path or a buffer, in the
    current layout (an older file's contents come out with units and NeXus groups)."""
    try:
        with h5py.File(target, "w", libver=LIBVER) as f:
            for name, data in cols.items():
                f.create_dataset(name, data=data, maxshape=(None, *data.shape[1:]), chunks=True)
            f.create_dataset(
                "events", data=np.array([json.dumps(e) for e in events], dtype=EVENT_DTYPE), maxshape=(None,)
            )
            for key, value in attrs.items():
                _put_attr(f, key, value)
            n_wires = int(cols["T_meas_C"].shape[1]) if "T_meas_C" in cols else 1
            _describe(f, n_wires, attrs)
    except _errors() as exc:
        where = target if isinstance(target, Path) else Path("<buffer>")
        raise storage_error(where, "writing a copy", exc) from None


def _describe(f: h5py.File, n_wires: int, attrs: dict[str, Any]) -> None:
    """Units and long names on every dataset, and the NeXus groups: NXentry `/entry` and
    NXdata `/entry/data` (hard links to the same datasets: nothing is copied)."""
    if "wire" not in f:
        f.create_dataset("wire", data=np.arange(n_wires, dtype="<i8"))
    for name, obj in f.items():
        if isinstance(obj, h5py.Dataset):
            units, long_name = DESCRIPTIONS.get(name, ("", name))
            obj.attrs["units"] = units
            obj.attrs["long_name"] = long_name
    f.attrs.update({"NX_class": "NXroot", "default": "entry", "layout": LAYOUT, "creator": "smalab"})
    entry = f.require_group("entry")
    entry.attrs.update({"NX_class": "NXentry", "default": "data"})
    spec = attrs.get("trajectory")
    spec = _json_or(spec, {}) if isinstance(spec, str) else spec
    name = spec.get("name") if isinstance(spec, dict) else None
    texts = {
        "title": f"SMA Lab run {attrs.get('run_id', '?')}" + (f": {name}" if name else ""),
        "entry_identifier": str(attrs.get("run_id", "")),
        "entry_identifier_uuid": str(attrs.get("uuid", "")),
        "start_time": str(attrs.get("start_time", "")),
        "program_name": "smalab",
    }
    for key, text in texts.items():
        if key not in entry and text:
            entry.create_dataset(key, data=text, dtype=EVENT_DTYPE)
    if "program_name" in entry:
        entry["program_name"].attrs["version"] = str(attrs.get("version", ""))
    data = entry.require_group("data")
    data.attrs.update(
        {
            "NX_class": "NXdata",
            "signal": "T_meas_C",
            "auxiliary_signals": ["T_ref_C"],
            "axes": ["t_s", "wire"],
            "t_s_indices": 0,
            "wire_indices": 1,
        }
    )
    for key in (*PER_TICK, *PER_WIRE, *PER_JOINT, "wire", *DERIVED, *JOINT_DERIVED):
        if key in f and key not in data:
            data[key] = f[key]  # a hard link


def _ended(f: h5py.File) -> None:
    """`/entry/end_time` (NXentry), once, when a current-layout file is closed for good."""
    if "entry" in f and "end_time" not in f["entry"]:
        f["entry"].create_dataset("end_time", data=iso_time(time.time()), dtype=EVENT_DTYPE)


def _json_or(text: str, default: Any) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return default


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


def set_attrs(path: Path, attrs: dict[str, Any], action: str = "adding its figures") -> None:
    """Add attributes to a finished (closed) run file, e.g. its figures or its metadata.
    Only the root group's attributes change: no dataset is touched."""
    try:
        with _attr_lock, h5py.File(path, "a", libver=LIBVER) as f:
            for key, value in attrs.items():
                _put_attr(f, key, value)
    except (OSError, RuntimeError, ValueError) as exc:
        raise storage_error(path, action, exc) from None


def write_derived(path: Path, cols: dict[str, NDArray[Any]]) -> None:
    """The derived columns (DERIVED) into a finished run file, with their units, linked into
    /entry/data; a column the file already has is left as it is (data is never rewritten)."""
    try:
        with _attr_lock, h5py.File(path, "a", libver=LIBVER) as f:
            data = f["entry/data"] if "entry/data" in f else None
            for name, values in cols.items():
                if name in f:
                    continue
                ds = f.create_dataset(name, data=values, chunks=True, maxshape=(None, *values.shape[1:]))
                ds.attrs["units"], ds.attrs["long_name"] = DESCRIPTIONS.get(name, ("", name))
                if data is not None and name not in data:
                    data[name] = ds
    except (OSError, RuntimeError, ValueError, KeyError) as exc:
        raise storage_error(path, "adding its derived columns", exc) from None
