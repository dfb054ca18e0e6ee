"""Run files that describe themselves (issue 15 §1-2): units on every dataset, the NeXus
groups (checked with nexusformat), the wall clock of every tick, whole long events,
HDF5 1.10's format; files of the older layout still read; the index's uuid, metadata
and search; the metadata's merge and bounds."""

from __future__ import annotations

import datetime as dt
import json
import shutil
import sqlite3
import subprocess
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from nexusformat.nexus import nxload

from smalab.backend.errors import Invalid
from smalab.backend.instrument.tables import RunTables
from smalab.backend.storage import metadata, provenance, runfile
from smalab.backend.storage.index import Index
from smalab.backend.trajectories import RigLimits
from smalab.sim.params import RigParams, WireParams

SPEC = {"kind": "steps", "steps": [{"T_C": 35.0, "hold_s": 2.0}]}
W = 2


def rows(n: int, wires: int = W, start: int = 0, rid: int = 1) -> np.ndarray:
    dtype = np.dtype(
        [("tick", "<u8"), ("wall_s", "<f8"), ("run_id", "<i8"), ("t_traj_s", "<f8")]
        + [(name, runfile.DTYPES[name], (wires,)) for name in runfile.PER_WIRE]
    )
    r = np.zeros(n, dtype=dtype)
    r["tick"] = np.arange(start, start + n)
    r["wall_s"] = 1.8e9 + r["tick"] * 0.002
    r["run_id"] = rid
    r["t_traj_s"] = r["tick"] * 0.002
    r["T_meas_C"] = 30.0
    r["T_ref_C"] = 35.0
    return r


def attrs(rid: int = 1) -> dict[str, Any]:
    return {"run_id": rid, "trajectory": SPEC, "controller": "paper", "gains": {"paper": {}, "model": {}},
            "created": 1.0, "seed": 3, "preheat": 0, "purpose": "run", "calibration_version": 0,
            "uuid": "5b0b5a36-0d1f-4a8e-9a0e-2f2c8f6d2b11", "start_time": "2026-12-15T11:00:00.000+00:00",
            "versions": provenance.versions(), "metadata": {"sample": "W3", "tags": ["a"]}}  # fmt: skip


def finished(path: Path, n: int = 3000, event: dict[str, Any] | None = None) -> Path:
    w = runfile.RunWriter(path, W, attrs(), 0, 0.002, min_free_mb=0)
    w.append(rows(n))
    w.event(event or {"kind": "run_started", "tick": 0})
    w.flush()
    w.close({"state": "complete", "reason": "", "start_s": 0.0})
    cols = {name: np.full((n, W), 0.01) for name in runfile.DERIVED}
    runfile.write_derived(path, cols)
    return path


def test_every_dataset_has_units_and_nexus_finds_the_plot(tmp_path: Path) -> None:
    path = finished(tmp_path / "run-000001.h5")
    with h5py.File(path, "r") as f:
        # every data set (the NXentry's text fields, title and times, are not quantities)
        names = [k for k in f if isinstance(f[k], h5py.Dataset)]
        assert {"wall_s", "wire", "events", *runfile.DERIVED} <= set(names)
        assert set(names) - {"events"} <= set(f["entry/data"])
        missing = [name for name in names if "units" not in f[name].attrs]
        assert not missing
        assert f["T_meas_C"].attrs["units"] == "degC" and f["stress_MPa"].attrs["units"] == "MPa"
        assert f["entry/data/T_meas_C"] == f["T_meas_C"]  # a link, not a copy
        assert f.attrs["uuid"] == attrs()["uuid"] and json.loads(f.attrs["metadata"])["sample"] == "W3"
        assert f["entry/end_time"][()].decode().startswith("20")
    root = nxload(str(path))
    assert root.nxclass == "NXroot" and root.attrs["default"] == "entry"
    data = root.plottable_data  # what h5web/silx/nexusformat follow: NXroot -> default -> NXdata
    assert data is not None and data.nxpath == "/entry/data"
    assert data.nxsignal.nxname == "T_meas_C" and data.nxsignal.shape == (3000, W)
    assert [a.nxname for a in data.nxaxes] == ["t_s", "wire"]
    assert data.nxaxes[0].attrs["units"] == "s"
    assert root["entry/entry_identifier_uuid"].nxvalue == attrs()["uuid"]


def test_the_wall_clock_of_every_tick_is_kept(tmp_path: Path) -> None:
    _, cols, _ = runfile.read(finished(tmp_path / "run-000001.h5"))
    np.testing.assert_allclose(cols["wall_s"], 1.8e9 + np.arange(3000) * 0.002)
    assert cols["stress_MPa"].shape == (3000, W)


def test_a_long_event_is_kept_whole(tmp_path: Path) -> None:
    long = {"kind": "gains", "note": "é" * 9000}  # 18 kB of UTF-8: S4096 cut it into invalid JSON
    path = finished(tmp_path / "run-000001.h5", event=long)
    _, _, events = runfile.read(path)
    assert events == [long]
    snap = tmp_path / "copy.h5"
    runfile.write_plain(snap, *runfile.read(path))  # the snapshot/repair copy keeps it too
    assert runfile.read(snap)[2] == [long]


def test_the_file_is_in_hdf5_1_10s_format(tmp_path: Path) -> None:
    """The writer bounds the format to HDF5 1.10's (no 1.10 library is on this machine to open
    it with: this checks the bounds each writer opens with, and the superblock it made)."""
    path = tmp_path / "run-000001.h5"
    w = runfile.RunWriter(path, W, attrs(), 0, 0.002, min_free_mb=0)
    assert w._f.libver == ("v110", "v110")
    w.close({"state": "complete"})
    assert path.read_bytes()[8] == 3  # superblock version 3: the one HDF5 1.10 introduced for SWMR
    copy = tmp_path / "copy.h5"
    runfile.write_plain(copy, *runfile.read(path))
    with h5py.File(copy, "r") as f:
        assert f.attrs["layout"] == runfile.LAYOUT


def test_hdf5_1_10s_own_h5dump_reads_a_run_file(tmp_path: Path) -> None:
    """Debian 12's h5dump is HDF5 1.10 (scripts/system-deps installs it): a finished file and
    its snapshot copy open in it, units, NeXus attributes and the long event included."""
    h5dump = shutil.which("h5dump")
    assert h5dump is not None, "h5dump is missing: bash scripts/system-deps (hdf5-tools)"
    long = {"kind": "note", "text": "long " * 2000}
    path = finished(tmp_path / "run-000001.h5", event=long)
    copy = tmp_path / "copy.h5"
    runfile.write_plain(copy, *runfile.read(path))
    for p in (path, copy):
        out = subprocess.run([h5dump, "-A", str(p)], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert '"NXdata"' in out.stdout and '"degC"' in out.stdout
        events = subprocess.run([h5dump, "-d", "/events", str(p)], capture_output=True, text=True, timeout=60)
        assert events.returncode == 0 and events.stdout.count("long ") == 2000, events.stderr


def old_layout(path: Path, n: int = 2000) -> Path:
    """A run file as SMA Lab wrote them before layout 2: no wall_s, units or NeXus groups,
    events as S4096 (one cut short, as they were)."""
    r = rows(n, wires=1)
    with h5py.File(path, "w") as f:
        f["tick"] = r["tick"]
        f["t_s"] = r["tick"] * 0.002
        f["t_traj_s"] = r["t_traj_s"]
        for name in runfile.PER_WIRE:
            f[name] = r[name]
        cut = json.dumps({"kind": "note", "text": "x" * 5000}).encode()[:4096]
        f["events"] = np.array([json.dumps({"kind": "run_started"}).encode(), cut], dtype="S4096")
        for key, value in {**attrs(), "state": "complete", "start_s": 0.0}.items():
            if key not in ("uuid", "versions", "metadata", "start_time"):
                f.attrs[key] = value if isinstance(value, str | int | float) else json.dumps(value)
    return path


def test_an_old_layout_file_still_reads_as_a_table_and_a_csv(tmp_path: Path) -> None:
    path = old_layout(tmp_path / "run-000001.h5")
    a, cols, events = runfile.read(path)
    assert "wall_s" not in cols and len(cols["tick"]) == 2000
    assert events[0] == {"kind": "run_started"} and events[1]["kind"] == "truncated"
    rig = RigParams()
    tables = RunTables(rig, WireParams(), RigLimits.for_rig(rig, WireParams(), 90.0, 200.0), 100)
    table, refs = tables.file_table(path)
    assert len(table.t_s) == 2000 and refs[0] is not None
    assert table.csv_text().splitlines()[0].startswith("t_s,t_traj_s,T_ref_C")
    copy = tmp_path / "run-000002.h5"
    runfile.write_plain(copy, a, cols, events)  # repaired or snapshotted: the new layout around it
    assert nxload(str(copy)).plottable_data.nxsignal.nxname == "T_meas_C"


def test_the_index_gives_each_run_a_uuid_and_searches_metadata(tmp_path: Path) -> None:
    index = Index(tmp_path / "index.sqlite")
    tid = index.add_trajectory(None, "steps", 2.0, SPEC)
    runs = [
        index.add_run(
            tid, "paper", 0, False, 2.0, {}, lambda r: tmp_path / f"runs/run-{r:06d}.h5", metadata=meta
        )  # fmt: skip
        for meta in (
            {"sample": "W3-nitinol", "tags": ["ramp", "A"]},
            {"operator": "Ann", "tags": ["A"]},
            None,
        )
    ]
    uuids = {index.run(r).uuid for r in runs}  # type: ignore[union-attr]
    assert len(uuids) == 3 and all(len(u) == 36 for u in uuids)
    assert [r.id for r in index.search(tags=["A"])] == runs[:2]
    assert [r.id for r in index.search(tags=["A", "ramp"])] == runs[:1]
    assert [r.id for r in index.search(q="nitinol")] == runs[:1]
    assert [r.id for r in index.search(q="ann")] == runs[1:2]  # case-insensitive
    assert index.search(q="nobody") == []
    index.close()


def test_an_older_index_gains_the_columns_and_uuids(tmp_path: Path) -> None:
    db = sqlite3.connect(tmp_path / "index.sqlite")
    db.executescript(
        "CREATE TABLE trajectories (id INTEGER PRIMARY KEY AUTOINCREMENT, created_s REAL NOT NULL,"
        " name TEXT, kind TEXT NOT NULL, duration_s REAL NOT NULL, spec TEXT NOT NULL,"
        " deleted INTEGER NOT NULL DEFAULT 0);"
        "CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, created_s REAL NOT NULL,"
        " trajectory_id INTEGER NOT NULL, controller TEXT NOT NULL, state TEXT NOT NULL, reason TEXT,"
        " seed INTEGER, preheat INTEGER NOT NULL, started_s REAL, ended_s REAL,"
        " progress REAL NOT NULL DEFAULT 0,"
        " duration_s REAL NOT NULL, metrics TEXT, gains TEXT NOT NULL, path TEXT NOT NULL);"
        f"INSERT INTO trajectories VALUES (1, 1.0, NULL, 'steps', 2.0, '{json.dumps(SPEC)}', 0);"
        "INSERT INTO runs (created_s, trajectory_id, controller, state, preheat, duration_s, gains, path)"
        " VALUES (1.0, 1, 'paper', 'complete', 0, 2.0, '{}', 'runs/run-000001.h5');"
    )
    db.commit()
    db.close()
    index = Index(tmp_path / "index.sqlite", reindex=False)
    run = index.run(1)
    assert run is not None and len(run.uuid) == 36 and run.metadata == {} and run.versions is None
    index.close()


def test_a_reindexed_file_keeps_its_uuid_and_metadata(tmp_path: Path) -> None:
    finished(tmp_path / "runs/run-000001.h5")
    index = Index(tmp_path / "index.sqlite")
    run = index.run(1)
    assert run is not None and run.uuid == attrs()["uuid"] and run.metadata["sample"] == "W3"
    assert run.versions is not None and run.versions["h5py"] == h5py.__version__
    index.close()


def test_metadata_merges_as_a_json_merge_patch_and_is_bounded() -> None:
    base = {"sample": "W3", "tags": ["a"], "extra": {"humidity_pct": 40, "room": "B12"}}
    out = metadata.merge_patch(base, {"sample": None, "tags": ["b"], "extra": {"room": None, "rig": 2}})
    assert out == {"tags": ["b"], "extra": {"humidity_pct": 40, "rig": 2}}
    assert base["sample"] == "W3"  # not changed
    assert metadata.checked({"tags": ["a", " a ", "b"]}) == {"tags": ["a", "b"]}
    with pytest.raises(Invalid, match="over the 16384 byte limit"):
        metadata.checked({"notes": "x" * 17000})
    with pytest.raises(Invalid, match="tags"):
        metadata.checked({"tags": "a,b"})
    assert metadata.from_pairs(["sample=W3", "humidity_pct=40"], ["ramp"]) == {
        "sample": "W3", "extra": {"humidity_pct": "40"}, "tags": ["ramp"]
    }  # fmt: skip
    with pytest.raises(ValueError, match="KEY=VALUE"):
        metadata.from_pairs(["sample"], [])


def test_versions_name_the_software_and_no_git_is_no_failure(tmp_path: Path) -> None:
    v = provenance.versions()
    assert {"smalab", "numpy", "scipy", "h5py", "git_commit"} <= set(v)
    assert provenance.git_state(tmp_path) == (None, None)  # not a checkout
    stamp = dt.datetime.fromisoformat(provenance.iso_time(1.8e9))
    assert stamp.tzinfo is not None and stamp.timestamp() == 1.8e9
