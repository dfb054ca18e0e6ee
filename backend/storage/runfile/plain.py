"""Finished (plain, non-SWMR) run files: a whole copy written at once, and the additions a
closed file gets (root attributes: figures, metadata; the derived columns). One writer of a
closed file at a time (`attr_lock`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np
from numpy.typing import NDArray

from smalab.backend.storage.runfile.layout import (
    DESCRIPTIONS,
    EVENT_DTYPE,
    H5_ERRORS,
    LIBVER,
    attr_lock,
    describe,
    put_attr,
    storage_error,
)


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
                put_attr(f, key, value)
            n_wires = int(cols["T_meas_C"].shape[1]) if "T_meas_C" in cols else 1
            describe(f, n_wires, attrs)
    except H5_ERRORS as exc:
        where = target if isinstance(target, Path) else Path("<buffer>")
        raise storage_error(where, "writing a copy", exc) from None


def set_attrs(path: Path, attrs: dict[str, Any], action: str = "adding its figures") -> None:
    """Add attributes to a finished (closed) run file, e.g. its figures or its metadata.
    Only the root group's attributes change: no dataset is touched."""
    try:
        with attr_lock, h5py.File(path, "a", libver=LIBVER) as f:
            for key, value in attrs.items():
                put_attr(f, key, value)
    except (OSError, RuntimeError, ValueError) as exc:
        raise storage_error(path, action, exc) from None


def write_derived(path: Path, cols: dict[str, NDArray[Any]]) -> None:
    """The derived columns (DERIVED) into a finished run file, with their units, linked into
    /entry/data; a column the file already has is left as it is (data is never rewritten)."""
    try:
        with attr_lock, h5py.File(path, "a", libver=LIBVER) as f:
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
