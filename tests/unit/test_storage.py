"""The storage layer on real files: run files never overwritten, faults as StorageError
(never a bare h5py/OS error, never a crash), corrupt files and indexes named, relative
paths, re-indexing and repair."""

from __future__ import annotations

import errno
import hashlib
import json
import shutil
import sqlite3
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from smalab.backend.calibration.store import CalibrationStore
from smalab.backend.storage import runfile, space
from smalab.backend.storage.check import open_storage, repair_storage
from smalab.backend.storage.errors import (
    CorruptIndex,
    CorruptRunFile,
    RunFileExists,
    StorageError,
    StorageFull,
)
from smalab.backend.storage.index import Index

SPEC = {"kind": "steps", "steps": [{"T_C": 35.0, "hold_s": 2.0}]}
ROW = np.dtype(
    [("tick", "<u8"), ("run_id", "<u4"), ("t_traj_s", "<f8")]
    + [(n, runfile.DTYPES[n], (1,)) for n in runfile.PER_WIRE]
)


def rows(n: int, start: int = 0, rid: int = 1) -> np.ndarray:
    r = np.zeros(n, dtype=ROW)
    r["tick"] = np.arange(start, start + n)
    r["run_id"] = rid
    r["t_traj_s"] = r["tick"] * 0.002
    r["T_meas_C"] = 30.0
    return r


def attrs(rid: int) -> dict[str, Any]:
    gains = {"paper": {"kp": 1.0}, "model": {}}
    return {"run_id": rid, "trajectory": SPEC, "controller": "paper", "gains": gains, "created": 1.0,
            "seed": 3, "preheat": 0, "purpose": "run", "calibration_version": 0}  # fmt: skip


def record_run(index: Index, folder: Path, n: int = 1000) -> int:
    """One finished run as the instrument records it: a row, a file, the final state."""
    tid = (
        index.trajectories()[0].id if index.trajectories() else index.add_trajectory(None, "steps", 2.0, SPEC)
    )
    rid = index.add_run(
        tid, "paper", 3, False, 2.0, {"paper": {}, "model": {}}, lambda r: folder / f"runs/run-{r:06d}.h5"
    )
    w = runfile.RunWriter(Path(index.run(rid).path), 1, attrs(rid), 0, 0.002, min_free_mb=0)  # type: ignore[union-attr]
    w.append(rows(n, rid=rid))
    w.flush()
    w.close({"state": "complete", "reason": "", "start_s": 0.0, "metrics": [{"rms": 0.5}]})
    index.update_run(rid, state="complete", progress=1.0)
    return rid


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- run files ------------------------------------------------------------------------
def test_a_run_file_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "run-000001.h5"
    w = runfile.RunWriter(path, 1, attrs(1), 0, 0.002, min_free_mb=0)
    w.append(rows(100))
    w.close({"state": "complete"})
    before = digest(path)
    with pytest.raises(RunFileExists, match="run-000001.h5 already exists"):
        runfile.RunWriter(path, 1, attrs(1), 0, 0.002, min_free_mb=0)
    assert digest(path) == before


def test_below_the_margin_the_writer_stops_and_the_file_stays_readable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "run-000001.h5"
    free = {"bytes": 10**9}
    monkeypatch.setattr(space, "free_bytes", lambda _p: free["bytes"])
    w = runfile.RunWriter(path, 1, attrs(1), 0, 0.002, min_free_mb=64)
    w.append(rows(500))
    w.flush()
    free["bytes"] = 63 * space.MB
    w.append(rows(500, 500))
    with pytest.raises(StorageFull, match=r"63\.0 MB free.*below the 64 MB margin"):
        w.flush()
    assert not (tmp_path / "run-000001.h5.reserve").exists()
    a, cols, _ = runfile.read(path)  # closed: readable by anyone, marked incomplete
    assert a["state"] == "incomplete" and "margin" in a["reason"]
    assert len(cols["tick"]) == 500
    w.append(rows(10, 1000))  # after the fault nothing is written, nothing raises again
    w.flush()
    assert w.dropped_rows == 510
    w.close({"state": "tripped", "reason": "storage nearly full"})
    a, cols, _ = runfile.read(path)
    assert a["state"] == "tripped" and "margin" in a["storage_fault"] and len(cols["tick"]) == 500


def test_a_write_error_is_a_storage_error_not_an_os_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A fake filesystem error (for machines where no tmpfs can be mounted)."""
    path = tmp_path / "run-000001.h5"
    w = runfile.RunWriter(path, 1, attrs(1), 0, 0.002, min_free_mb=0)
    w.append(rows(100))
    w.flush()
    w.append(rows(100, 100))

    def enospc() -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(w, "_write", enospc)
    with pytest.raises(StorageFull, match="disk is full"):
        w.flush()
    w.close({"state": "tripped"})
    assert runfile.read(path)[0]["state"] == "tripped"
    w2 = runfile.RunWriter(tmp_path / "run-000002.h5", 1, attrs(2), 0, 0.002, min_free_mb=0)
    monkeypatch.setattr(w2, "_write", lambda: (_ for _ in ()).throw(RuntimeError("Can't write data (EIO)")))
    w2.append(rows(10))
    with pytest.raises(StorageError, match="run-000002.h5: writing failed: Can't write data") as info:
        w2.flush()
    assert not isinstance(info.value, StorageFull)


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A real 8 MB tmpfs (root only; skipped where mounting is not allowed)."""
    where = tmp_path / "tmpfs"
    where.mkdir()
    p = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(where)], capture_output=True, text=True
    )
    if p.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({p.stderr.strip() or p.returncode}); the fake-error tests cover it"
        )
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


FILL = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    sys.path.insert(0, {tests!r})
    from unit.test_storage import rows, attrs
    from smalab.backend.storage import runfile
    from smalab.backend.storage.errors import StorageError
    from smalab.backend.storage.runfile import writer
    margin = float(sys.argv[2])
    if margin == 0:  # the disk filled by someone else between two checks: the write itself fails
        writer.check_free = lambda *a, **k: None
    w = runfile.RunWriter(Path(sys.argv[1]), 1, attrs(1), 0, 0.002, min_free_mb=margin)
    for i in range(10000):
        w.append(rows(500, 500 * i))
        for k in range(3):
            w.event({{"kind": "x", "i": i}})
        try:
            w.flush()
        except StorageError as exc:
            print(type(exc).__name__, exc)
            break
    w.close({{"state": "tripped", "reason": "storage"}})
    a, cols, _ = runfile.read(Path(sys.argv[1]))
    print(a["state"], len(cols["tick"]))
    """
)


@pytest.mark.parametrize("margin", [1.0, 0.0])
def test_disk_full_on_a_real_tmpfs_ends_cleanly(tmpfs: Path, tmp_path: Path, margin: float) -> None:
    """On an 8 MB tmpfs libhdf5 used to segfault once the disk filled. Now: StorageFull, the
    file closed and readable, exit 0 (in a subprocess, so a crash could not take pytest down)."""
    script = tmp_path / "fill.py"
    script.write_text(FILL.format(tests=str(Path(__file__).resolve().parents[1])))
    p = subprocess.run([sys.executable, str(script), str(tmpfs / "run-000001.h5"), str(margin)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stdout + p.stderr[-3000:]
    first, last = p.stdout.strip().splitlines()[-2:]
    assert first.startswith("StorageFull"), p.stdout
    state, n = last.split()
    assert state == "tripped" and int(n) > 10_000


def test_a_corrupt_run_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "run-000001.h5"
    w = runfile.RunWriter(path, 1, attrs(1), 0, 0.002, min_free_mb=0)
    w.append(rows(20000))
    w.close({"state": "complete"})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(CorruptRunFile, match="run-000001.h5 cannot be read"):
        runfile.read(path)
    # Cut short of its metadata: an SWMR reader of it would retry without end under h5py's
    # global lock (a finished file cut to 100 kB hung the server's note and events routes).
    path.write_bytes(data[:100_000])
    for read in (runfile.read_events, runfile.read_attrs, runfile.read):
        with pytest.raises(CorruptRunFile, match="truncated"):
            read(path)
    path.write_bytes(b"\0garbage" * 1000)  # not HDF5 at all
    with pytest.raises(CorruptRunFile, match="run-000001.h5"):
        runfile.read(path)
    with h5py.File(path, "w") as f:  # HDF5, but not a run file
        f["other"] = [1, 2, 3]
    with pytest.raises(CorruptRunFile, match="run-000001.h5"):
        runfile.read(path)
    with pytest.raises(CorruptRunFile, match="missing"):
        runfile.read(tmp_path / "run-000009.h5")


# -- the index ----------------------------------------------------------------------------
def test_an_emptied_index_reindexes_old_run_files_and_keeps_them(tmp_path: Path) -> None:
    index = Index(tmp_path / "index.sqlite")
    record_run(index, tmp_path)
    record_run(index, tmp_path)
    index.close()
    old = {p.name: digest(p) for p in (tmp_path / "runs").iterdir()}
    (tmp_path / "index.sqlite").write_bytes(b"")  # emptied
    for side in ("-wal", "-shm"):
        (tmp_path / f"index.sqlite{side}").unlink(missing_ok=True)
    storage = open_storage(tmp_path)
    assert [p.name for p in storage.reindexed] == ["run-000001.h5", "run-000002.h5"]
    assert "2 run files were not in the index" in storage.notes()[0]
    runs = storage.index.runs()
    assert [(r.id, r.state, r.seed, r.controller) for r in runs] == [(1, "complete", 3, "paper")] * 1 + [
        (2, "complete", 3, "paper")
    ]
    assert runs[0].metrics == [{"rms": 0.5}] and runs[0].gains["paper"] == {"kp": 1.0}
    assert storage.index.trajectories()[0].spec == SPEC  # one trajectory, from the files' copy
    rid = record_run(storage.index, tmp_path)
    assert rid == 3 and Path(storage.index.run(3).path).name == "run-000003.h5"  # type: ignore[union-attr]
    for name, h in old.items():
        assert digest(tmp_path / "runs" / name) == h  # byte for byte
    storage.close()


def test_new_runs_are_numbered_past_every_run_file(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir(parents=True)
    w = runfile.RunWriter(tmp_path / "runs/run-000007.h5", 1, attrs(3), 0, 0.002, min_free_mb=0)  # id != name
    w.close({"state": "stopped"})
    index = Index(tmp_path / "index.sqlite")
    assert [r.id for r in index.runs()] == [3]
    assert record_run(index, tmp_path) == 8


def damage_pages(path: Path) -> None:
    data = bytearray(path.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    for k in range(2, len(data) // page):
        data[k * page : k * page + 100] = b"\xff" * 100
    path.write_bytes(bytes(data))


def make_index(folder: Path, runs: int) -> None:
    index = Index(folder / "index.sqlite")
    for _ in range(runs):
        record_run(index, folder)
    for i in range(300):  # enough rows for several pages
        index.add_trajectory(f"t{i}", "steps", 2.0, {**SPEC, "name": "x" * 200})
    index._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    index.close()


@pytest.mark.parametrize("damage", ["header", "pages"])
def test_a_corrupt_index_is_refused_in_one_line_and_repair_rebuilds_it(tmp_path: Path, damage: str) -> None:
    make_index(tmp_path, runs=2)
    path = tmp_path / "index.sqlite"
    if damage == "header":
        data = path.read_bytes()
        path.write_bytes(b"this is not a database!!" + data[24:])
    else:
        damage_pages(path)
    broken = path.read_bytes()
    with pytest.raises(CorruptIndex) as info:
        open_storage(tmp_path)
    assert str(info.value).startswith(f"index {path} is damaged: ") and "\n" not in str(info.value)
    report = repair_storage(tmp_path)
    assert report.rebuilt and report.aside is not None and report.aside.read_bytes() == broken
    lines = report.lines()
    assert lines[0].startswith(f"index {path} was damaged") and "kept aside as" in lines[0]
    storage = open_storage(tmp_path)
    assert [(r.id, r.state) for r in storage.index.runs()] == [(1, "complete"), (2, "complete")]
    assert record_run(storage.index, tmp_path) == 3
    storage.close()
    assert not repair_storage(tmp_path).rebuilt  # sound now: nothing to do


def test_repair_keeps_the_rows_it_can_read(tmp_path: Path) -> None:
    make_index(tmp_path, runs=1)
    index = Index(tmp_path / "index.sqlite")
    index.update_run(1, reason="a note only the index had")
    index.close()
    report = repair_storage(tmp_path, rebuild=True)
    assert report.salvaged == {"trajectories": 301, "runs": 1}
    index = Index(tmp_path / "index.sqlite")
    assert index.run(1).reason == "a note only the index had"  # type: ignore[union-attr]
    assert len(index.trajectories()) == 301


def test_paths_are_relative_so_a_moved_folder_serves_its_runs(tmp_path: Path) -> None:
    a = tmp_path / "a"
    index = Index(a / "index.sqlite")
    record_run(index, a)
    stored = index._db.execute("SELECT path FROM runs").fetchone()[0]
    assert stored == "runs/run-000001.h5"
    index.close()
    b = tmp_path / "b"
    shutil.move(a, b)
    index = Index(b / "index.sqlite")
    path = Path(index.run(1).path)  # type: ignore[union-attr]
    assert path == (b / "runs/run-000001.h5").resolve()
    assert len(runfile.read(path)[1]["tick"]) == 1000
    index.close()


def test_old_absolute_paths_are_migrated(tmp_path: Path) -> None:
    old = tmp_path / "old"
    index = Index(old / "index.sqlite")
    record_run(index, old)
    index._db.execute("UPDATE runs SET path = ?", ("/some/old/place/data/runs/run-000001.h5",))
    index.close()
    index = Index(old / "index.sqlite")
    assert index._db.execute("SELECT path FROM runs").fetchone()[0] == "runs/run-000001.h5"
    assert Path(index.run(1).path).exists()  # type: ignore[union-attr]
    assert index.reindexed == []  # the file is the row's, not an orphan


def test_a_full_disk_opens_the_index_read_only(tmpfs: Path) -> None:
    folder = tmpfs / "data"
    index = Index(folder / "index.sqlite")
    record_run(index, folder, n=100)
    index.close()
    with (tmpfs / "filler").open("wb") as fh:
        with pytest.raises(OSError):
            while True:
                fh.write(bytes(65536))
                fh.flush()
    storage = open_storage(folder, min_free_mb=64)
    assert storage.full is not None and "below the 64 MB margin" in storage.full
    assert "serving read-only" in storage.notes()[0]
    assert [r.state for r in storage.index.runs()] == ["complete"]
    with pytest.raises(StorageFull):
        storage.index.update_run(1, progress=0.5)
    with pytest.raises(StorageFull):
        runfile.RunWriter(folder / "runs/run-000002.h5", 1, attrs(2), 0, 0.002, min_free_mb=0)
    storage.close()


# -- calibrations --------------------------------------------------------------------------
def test_a_corrupt_calibration_is_skipped_and_named(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    store = CalibrationStore(tmp_path / "cal")
    for v in (1, 2):
        n, _ = store.new_version()
        store.write(n, {"thermal": None, "n": v})
    store.activate(2)
    assert store.active == 2 and store.problem is None
    bad = tmp_path / "cal/v2/calibration.json"
    bad.write_text('{"thermal": ')  # the active one, cut short
    assert store.active is None
    assert store.problem is not None and str(bad) in store.problem and "rig file's values" in store.problem
    assert store.versions() == [1] and str(bad) in store.unreadable()[2]
    assert store.get(2) is None
    assert any(str(bad) in r.getMessage() for r in caplog.records)
    assert store.new_version()[0] == 3  # the bad one's number is not reused
    store.activate(1)
    assert store.active == 1 and store.problem is None
    (tmp_path / "cal/active.json").write_bytes(b"\xff\xfe garbage")
    assert store.active is None and "active.json" in (store.problem or "")
    (tmp_path / "cal/active.json").write_text(json.dumps([1]))
    assert store.active is None and "not an object" in (store.problem or "")


def test_sqlite_errors_are_storage_errors(tmp_path: Path) -> None:
    index = Index(tmp_path / "index.sqlite")
    index._db.close()
    with pytest.raises(StorageError, match="index"):
        index.runs()
    assert not isinstance(sqlite3.ProgrammingError(), StorageError)
