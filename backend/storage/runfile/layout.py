"""A run file's layout: its datasets, their types and units, the NeXus groups, and the
helpers every part of the run file package shares (attributes, errors, the one lock for
writers of a closed file). docs/data.md has the layout in full."""

from __future__ import annotations

import errno
import json
import threading
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.errors import StorageError, StorageFull
from smalab.backend.storage.provenance import iso_time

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
# columns, a metadata edit, a note): two handles writing one file's metadata would race.
attr_lock = threading.Lock()

H5_ERRORS: tuple[type[Exception], ...] = (OSError, RuntimeError, ValueError, KeyError, TypeError)
"""What h5py and the OS raise for a failed write or read."""
READ_ERRORS: tuple[type[Exception], ...] = (*H5_ERRORS, json.JSONDecodeError, UnicodeDecodeError)


def storage_error(path: Path, action: str, exc: BaseException) -> StorageError:
    """An h5py/OS error as a StorageError naming the file (StorageFull for no space)."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    full = "errno = 28" in str(exc) or "No space left" in str(exc)  # h5py's text for ENOSPC
    if getattr(exc, "errno", None) == errno.ENOSPC or full:
        return StorageFull(f"run file {path}: the disk is full ({action})")
    return StorageError(f"run file {path}: {action} failed: {text}")


def columns(rows: NDArray[np.void], tick0: int, tick_s: float, n_joints: int) -> dict[str, NDArray[Any]]:
    """The file's per-tick columns of a batch of ring rows (`t_s`: run time from `tick0`)."""
    k = len(rows)
    names = rows.dtype.names or ()
    cols: dict[str, NDArray[Any]] = {
        "tick": rows["tick"],
        "t_s": (rows["tick"].astype(np.float64) - tick0) * tick_s,
        "wall_s": rows["wall_s"] if "wall_s" in names else np.full(k, np.nan),
        "t_traj_s": rows["t_traj_s"],
    }
    for name in PER_WIRE:
        cols[name] = rows[name]
    for name in PER_JOINT if n_joints else ():
        cols[name] = rows[name] if name in names else np.zeros((k, n_joints), dtype="<i8")
    return cols


def why(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def attr_value(value: Any) -> Any:
    """An HDF5 attribute as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def put_attr(f: h5py.File, key: str, value: Any) -> None:
    f.attrs[key] = value if isinstance(value, str | int | float) else json.dumps(value)


def describe(f: h5py.File, n_wires: int, attrs: dict[str, Any]) -> None:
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
    spec = json_or(spec, {}) if isinstance(spec, str) else spec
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


def ended(f: h5py.File) -> None:
    """`/entry/end_time` (NXentry), once, when a current-layout file is closed for good."""
    if "entry" in f and "end_time" not in f["entry"]:
        f["entry"].create_dataset("end_time", data=iso_time(time.time()), dtype=EVENT_DTYPE)


def json_or(text: str, default: Any) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return default
