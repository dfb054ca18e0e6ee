"""A run file as an xarray Dataset, and the exports made from it: netCDF, CSV, parquet.

The Dataset has dimensions `time` (one per tick, coordinate t_s, run time in s) and
`wire`; each variable's `units` and `long_name` are in its attrs (runfile.DESCRIPTIONS);
the run's attributes (uuid, start_time, versions, metadata, config, ... as JSON text where
they are objects, so netCDF can hold them) are the Dataset's attrs; the events are the
variable `events` (JSON text) on dimension `event`, with `event_time` (run time, s) and
`event_kind`. netCDF is written with h5netcdf (no netCDF C library); parquet needs pyarrow
(`pip install 'smalab[parquet]'`), said in words when it is missing.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, BinaryIO, Literal

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from smalab.backend.storage import runfile

Format = Literal["netcdf", "csv", "parquet"]
FORMATS: tuple[Format, ...] = ("netcdf", "csv", "parquet")
SUFFIX = {"netcdf": ".nc", "csv": ".csv", "parquet": ".parquet"}
_NEXUS_ATTRS = ("NX_class", "default")
_RUN_TIME = {"units": "s", "long_name": "run time"}  # the file's own NeXus bookkeeping, not the run's


class ExportError(Exception):
    """An export that cannot be made (a missing optional library, a bad format); said in words."""


def dataset(source: Path | BinaryIO) -> xr.Dataset:
    """A run file (a path, or the bytes of one) as a Dataset. Raises CorruptRunFile."""
    if isinstance(source, Path):
        attrs, cols, events = runfile.read(source)
    else:
        attrs, cols, events = _read_buffer(source)
    return from_columns(attrs, cols, events)


def _read_buffer(buf: BinaryIO) -> tuple[dict[str, Any], dict[str, NDArray[Any]], list[dict[str, Any]]]:
    import tempfile

    with tempfile.TemporaryDirectory(prefix="smalab-") as folder:  # h5py reads a path most simply
        path = Path(folder) / "run.h5"
        path.write_bytes(buf.read())
        return runfile.read(path)


def from_columns(
    attrs: dict[str, Any], cols: dict[str, NDArray[Any]], events: list[dict[str, Any]]
) -> xr.Dataset:
    """The Dataset of a run's attributes, per-tick columns and events (as runfile.read gives them)."""
    t_s = np.asarray(cols["t_s"], dtype=np.float64)
    n_wires = int(cols["T_meas_C"].shape[1]) if cols["T_meas_C"].ndim == 2 else 1
    coords: dict[str, Any] = {
        "time": ("time", t_s, _describe("t_s")),
        "wire": ("wire", np.arange(n_wires), _describe("wire")),
    }
    for name in ("tick", "t_traj_s", "wall_s"):
        if name in cols:
            coords[name] = ("time", cols[name], _describe(name))
    data: dict[str, Any] = {}
    for name in (*runfile.PER_WIRE, *runfile.DERIVED):
        if name in cols:
            data[name] = (
                ("time", "wire"),
                np.asarray(cols[name]).reshape(len(t_s), n_wires),
                _describe(name),
            )
    joint_names = [n for n in (*runfile.PER_JOINT, *runfile.JOINT_DERIVED) if n in cols]
    if joint_names:  # a rig with joints: (time, joint) per joint
        coords["joint"] = (
            "joint",
            np.arange(np.asarray(cols[joint_names[0]]).shape[1]),
            {"long_name": "joint"},
        )
        for name in joint_names:
            data[name] = (("time", "joint"), np.asarray(cols[name]), _describe(name))
    tick0 = float(cols["tick"][0]) - t_s[0] / _tick_s(attrs, t_s) if len(t_s) else 0.0
    ev_time = [
        (float(e["tick"]) - tick0) * _tick_s(attrs, t_s) if isinstance(e.get("tick"), int | float) else np.nan
        for e in events
    ]
    data["events"] = ("event", np.array([json.dumps(e) for e in events], dtype=object), _describe("events"))
    coords["event_time"] = (
        "event",
        np.array(ev_time, dtype=np.float64),
        {"units": "s", "long_name": "run time"},
    )
    coords["event_kind"] = ("event", np.array([str(e.get("kind", "")) for e in events], dtype=object))
    ds_attrs = {k: _netcdf_attr(v) for k, v in attrs.items() if k not in _NEXUS_ATTRS}
    return xr.Dataset(data, coords=coords, attrs=ds_attrs)


def _describe(name: str) -> dict[str, str]:
    units, long_name = runfile.DESCRIPTIONS.get(name, ("", name))
    return {"units": units, "long_name": long_name}


def _tick_s(attrs: dict[str, Any], t_s: NDArray[np.float64]) -> float:
    """The loop's tick, s: from the run's config, else from the run time's steps."""
    try:
        config: Any = attrs["config"]
        config = json.loads(config) if isinstance(config, str) else config
        return float(config["rig"]["tick_s"])
    except (KeyError, TypeError, ValueError):
        return float(np.median(np.diff(t_s))) if len(t_s) > 1 else 0.002


def _netcdf_attr(value: Any) -> Any:
    """An attribute netCDF can hold: text and numbers as they are, anything else as JSON text."""
    if isinstance(value, str | int | float) and not isinstance(value, bool):
        return value
    return json.dumps(value)


def metadata(ds: xr.Dataset) -> dict[str, Any]:
    """The run's metadata (sample, operator, notes, tags, extra, ...) from a Dataset's attrs."""
    text = ds.attrs.get("metadata")
    return json.loads(text) if isinstance(text, str) and text else {}


def events(ds: xr.Dataset) -> list[dict[str, Any]]:
    """The run's events, decoded."""
    return [json.loads(str(e)) for e in ds["events"].values]


# -- exports --------------------------------------------------------------------------------
def netcdf_bytes(ds: xr.Dataset) -> bytes:
    """The Dataset as a netCDF-4 file's bytes (h5netcdf)."""
    buf = io.BytesIO()
    ds.to_netcdf(buf, engine="h5netcdf", encoding=_encoding(ds))
    return buf.getvalue()


def _encoding(ds: xr.Dataset) -> dict[str, dict[str, Any]]:
    """Strings as variable-length UTF-8; NaN kept as NaN (no fill value invented)."""
    out: dict[str, dict[str, Any]] = {}
    for name in (*ds.data_vars, *ds.coords):
        if ds[name].dtype == object:
            out[str(name)] = {"dtype": str}
        elif ds[name].dtype.kind == "f":
            out[str(name)] = {"_FillValue": None}
    return out


def frame(ds: xr.Dataset) -> Any:
    """One row per tick, as the CSV has it: t_s, t_traj_s, wall_s, then each wire's columns
    (wires after the first with the suffix _1, _2, ...). A pandas DataFrame."""
    import pandas as pd

    from smalab.backend.runtable import WIRE_COLUMNS

    cols: dict[str, Any] = {"t_s": ds["time"].values}
    for name in ("t_traj_s", "wall_s"):
        if name in ds.coords:
            cols[name] = ds[name].values
    names = [*WIRE_COLUMNS, *(n for n in runfile.DERIVED if n not in WIRE_COLUMNS)]
    for w in range(ds.sizes["wire"]):
        for name in names:
            if name in ds.data_vars:
                cols[name if w == 0 else f"{name}_{w}"] = ds[name].values[:, w]
    return pd.DataFrame(cols)


def write(ds: xr.Dataset, out: Path, fmt: Format) -> None:
    """The Dataset to `out` as netCDF, CSV or parquet. Raises ExportError, OSError."""
    if fmt == "netcdf":
        out.write_bytes(netcdf_bytes(ds))
    elif fmt == "csv":
        frame(ds).to_csv(out, index=False)  # full precision: wall_s needs its 16 digits
    elif fmt == "parquet":
        write_parquet(ds, out)
    else:
        raise ExportError(f"unknown format {fmt!r}: give one of {', '.join(FORMATS)}")


def write_parquet(ds: xr.Dataset, out: Path) -> None:
    """One row per tick (as `frame`), the run's attributes in the schema's metadata (key
    `smalab`, JSON). Raises ExportError when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ExportError(
            "parquet needs pyarrow, which is not installed: pip install 'smalab[parquet]'"
        ) from None
    table = pa.Table.from_pandas(frame(ds), preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"smalab"] = json.dumps(dict(ds.attrs)).encode()
    units = {str(k): ds[k].attrs.get("units", "") for k in (*ds.data_vars, *ds.coords)}
    meta[b"smalab.units"] = json.dumps(units).encode()
    pq.write_table(table.replace_schema_metadata(meta), out)


# -- a headless run as a run file ---------------------------------------------------------------
def write_simulated(
    out: Path,
    table: Any,
    setup: Any,
    trajectories: list[dict[str, Any] | None],
    controllers: list[str],
    meta: dict[str, Any],
) -> None:
    """`smalab simulate --h5`: a headless run (its RunTable and RunSetup) as a run file of the
    instrument's layout, derived columns included (no wall clock: a headless run has none).
    Raises StorageError."""
    import time
    import uuid
    from dataclasses import asdict

    from smalab.backend import __version__, derived
    from smalab.backend.control.schedule import period_ticks
    from smalab.backend.storage.provenance import iso_time, versions

    n = len(table.t_s)
    per = period_ticks(setup.period_ms, setup.rig.tick_s)
    sigma, sd = derived.stress(table.T_meas_C, table.encoder_counts, setup.rig, setup.model_wire, per)
    cols: dict[str, NDArray[Any]] = {
        "tick": np.arange(n, dtype="<u8"),
        "t_s": table.t_s,
        "t_traj_s": table.t_traj_s,
        "T_meas_C": table.T_meas_C,
        "T_true_C": table.T_true_C,
        "T_ref_C": table.T_ref_C,
        "width_ms": np.asarray(table.width_ms, dtype="<f4"),
        "switch": np.asarray(table.switch, dtype="u1"),
        "encoder_counts": table.encoder_counts,
        "strain_model": table.strain_model,
        "strain_measured": table.strain_measured,
        "stress_MPa": sigma,
        "stress_sd_MPa": sd,
    }
    first = next((t for t in trajectories if t is not None), None)
    programs = [
        {"wire": w, "trajectory_id": None, "trajectory": t, "controller": c if t is not None else "off"}
        for w, (t, c) in enumerate(zip(trajectories, controllers, strict=True))
    ]
    now = time.time()
    attrs = {
        "run_id": 0,
        "uuid": str(uuid.uuid4()),
        "start_time": iso_time(now),
        "versions": versions(),
        "metadata": meta,
        "version": __version__,
        "state": "complete",
        "reason": "",
        "purpose": "simulate",
        "controller": controllers[0] if controllers else "paper",
        "seed": setup.seed,
        "preheat": int(setup.preheat),
        "created": now,
        "start_s": float(table.t_s[0] - table.t_traj_s[0]) if n else 0.0,
        "trajectory": first,
        "programs": programs,
        "config": {
            "rig": asdict(setup.rig),
            "model_wire": asdict(setup.model_wire),
            "period_ms": setup.period_ms,
        },
    }
    runfile.write_plain(out, attrs, cols, [])
