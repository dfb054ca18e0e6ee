"""One run, one HDF5 file, written as it goes.

While the run goes the file is open in SWMR mode (single writer, multiple
readers) and flushed at least once a second: HDF5 then keeps the file
readable whatever moment the process dies at (checked by SIGKILLing a
writer 40 times: 40 readable files). SWMR allows no new objects once on, so
every dataset and attribute is made first; the final state and figures are
written after the SWMR file is closed. A file left by a killed server opens
only in SWMR read mode; `repair` copies it to a plain file marked incomplete.

Layout: per-tick datasets (chunked, growing) `tick`, `t_s` (run time),
`t_traj_s`, `T_meas_C`, `T_true_C`, `T_ref_C`, `width_ms`, `switch`,
`encoder_counts` (shape (n, wires) where per wire); `events` (JSON strings);
attributes `run_id`, `version`, `state`, `config`, `gains`, `trajectory`,
`controller`, `seed`, `created`, later `start_s`, `reason`, `metrics`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np
from numpy.typing import NDArray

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


class RunWriter:
    def __init__(self, path: Path, n_wires: int, attrs: dict[str, Any], tick0: int, tick_s: float) -> None:
        self.path = path
        self.n_wires = n_wires
        self.tick0 = tick0
        self.tick_s = tick_s
        path.parent.mkdir(parents=True, exist_ok=True)
        self._rows: list[NDArray[np.void]] = []
        self._events: list[bytes] = []
        self.n = 0
        f = h5py.File(path, "w", libver="latest")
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
        self._f = f

    def append(self, rows: NDArray[np.void]) -> None:
        if len(rows):
            self._rows.append(rows)

    def event(self, event: dict[str, Any]) -> None:
        text = json.dumps(event, default=str).encode()
        self._events.append(text[:4096])

    def flush(self) -> None:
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

    def close(self, final_attrs: dict[str, Any]) -> None:
        self.flush()
        self._f.close()
        with h5py.File(self.path, "a") as f:
            for key, value in final_attrs.items():
                _put_attr(f, key, value)


def open_for_read(path: Path) -> h5py.File:
    """A finished file opens plainly; one left mid-write by a killed server in SWMR mode."""
    try:
        return h5py.File(path, "r")
    except OSError:
        return h5py.File(path, "r", libver="latest", swmr=True)


def _attr(value: Any) -> Any:
    """An HDF5 attribute as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _put_attr(f: h5py.File, key: str, value: Any) -> None:
    f.attrs[key] = value if isinstance(value, str | int | float) else json.dumps(value)


def read(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]], list[dict[str, Any]]]:
    """(attributes, per-tick columns, events) of a run file."""
    with open_for_read(path) as f:
        attrs = {k: _attr(v) for k, v in f.attrs.items()}
        cols = {name: f[name][:] for name in (*PER_TICK, *PER_WIRE)}
        n = min(len(c) for c in cols.values())  # a kill between datasets' writes
        cols = {k: v[:n] for k, v in cols.items()}
        events = [json.loads(e.rstrip(b"\0")) for e in f["events"][:]]
    return attrs, cols, events


def write_plain(
    target: Path | BinaryIO,
    attrs: dict[str, Any],
    cols: dict[str, NDArray[Any]],
    events: list[dict[str, Any]],
) -> None:
    """A finished (non-SWMR) run file with these contents, to a path or a buffer."""
    with h5py.File(target, "w") as f:
        for name, data in cols.items():
            f.create_dataset(name, data=data, maxshape=(None, *data.shape[1:]), chunks=True)
        f.create_dataset("events", data=np.array([json.dumps(e).encode() for e in events], dtype=EVENT_DTYPE))
        for key, value in attrs.items():
            _put_attr(f, key, value)


def repair(path: Path, final_attrs: dict[str, Any]) -> None:
    """Rewrite a file left by a killed writer as a plain, finished one (atomically)."""
    attrs, cols, events = read(path)
    tmp = path.with_name(path.name + ".repair")
    try:
        write_plain(tmp, {**attrs, **final_attrs}, cols, events)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def set_attrs(path: Path, attrs: dict[str, Any]) -> None:
    """Add attributes to a finished (closed) run file, e.g. its figures."""
    with h5py.File(path, "a") as f:
        for key, value in attrs.items():
            _put_attr(f, key, value)
