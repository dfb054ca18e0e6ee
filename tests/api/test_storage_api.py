"""Storage faults against a real `smalab serve`: an emptied or damaged index, a moved
folder, a corrupt run file or calibration, a full disk (a real tmpfs where it can be
mounted). Each test works on its own copy of one folder recorded by a real run."""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.server import Server

pytestmark = pytest.mark.timeout(900)  # each test starts a real server; the machine may be busy

SHORT = {"kind": "steps", "name": "short", "steps": [{"T_C": 35, "hold_s": 4}]}
RIG_CALIBRATIONS = "calibrations/simulated-rig"  # the built-in sim rig's folder


def smalab(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "smalab.backend.cli", *args], capture_output=True, text=True, timeout=timeout
    )


@contextlib.contextmanager
def serving(folder: Path, log_dir: Path | None = None) -> Iterator[Server]:
    """A real server on `folder`, its log beside it (or in log_dir); a generous start-up
    wait, as the machine may be busy."""
    srv = Server(folder, log_dir=log_dir or folder.parent)
    try:
        srv.start(wait=False)
        srv.wait_healthy(timeout_s=300)
        yield srv
    finally:
        srv.stop()


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A storage folder holding one complete run, recorded by a real server."""
    folder = tmp_path_factory.mktemp("recorded") / "data"
    with serving(folder) as srv:
        traj = srv.upload(SHORT)
        run = srv.start_run(traj["id"])
        assert srv.wait_run(run["id"], 120)["state"] == "complete"
    return folder


@pytest.fixture
def copy(recorded: Path, tmp_path: Path) -> Path:
    """This test's own copy of the recorded folder (a copied folder must serve its runs)."""
    dest = tmp_path / "copy" / "data"
    shutil.copytree(recorded, dest)
    return dest


def drop_index(folder: Path) -> None:
    (folder / "index.sqlite").write_bytes(b"")
    for side in ("-wal", "-shm"):
        (folder / f"index.sqlite{side}").unlink(missing_ok=True)


def test_an_emptied_index_never_costs_an_old_run_file(copy: Path) -> None:
    old = copy / "runs" / "run-000001.h5"
    before = digest(old)
    drop_index(copy)
    with serving(copy) as srv:
        assert "re-indexed: run-000001.h5" in srv.log.read_text()
        runs = srv.http.get("/api/runs").json()["data"]
        assert [(r["id"], r["state"]) for r in runs] == [(1, "complete")]
        assert srv.http.get("/api/runs/1/data.csv").status_code == 200
        traj = srv.upload(SHORT)
        new = srv.start_run(traj["id"])
        assert new["id"] == 2
        assert srv.wait_run(2, 120)["state"] == "complete"
    assert digest(old) == before  # byte for byte
    assert (copy / "runs" / "run-000002.h5").exists()


@pytest.mark.parametrize("damage", ["header", "pages"])
def test_a_corrupt_index_is_refused_in_one_line_before_serving(copy: Path, damage: str) -> None:
    index = copy / "index.sqlite"
    db = sqlite3.connect(index)
    db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    db.close()
    data = bytearray(index.read_bytes())
    if damage == "header":
        data[:16] = b"definitely not!!"
    else:
        page = int.from_bytes(data[16:18], "big")
        for k in range(1, len(data) // page):
            data[k * page : k * page + 64] = b"\xff" * 64
    index.write_bytes(bytes(data))
    p = smalab("serve", "--storage", str(copy), "--port", "0", timeout=300)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Panel and API at" not in p.stdout
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"smalab: error: index {index} is damaged: "), p.stderr
    assert f"smalab repair --storage {copy}" in lines[0]


def test_repair_rebuilds_the_index_from_the_run_files(copy: Path) -> None:
    (copy / "index.sqlite").write_bytes(b"garbage " * 512)
    p = smalab("repair", "--storage", str(copy), timeout=300)
    assert p.returncode == 0, p.stderr
    assert "kept aside as" in p.stdout and "1 run files re-indexed" in p.stdout
    assert [f.name for f in copy.glob("index.sqlite.broken-*")]
    with serving(copy) as srv:
        run = srv.http.get("/api/runs/1").json()
        assert run["state"] == "complete" and run["metrics"]
        assert srv.http.get("/api/runs/1/data.csv").status_code == 200


def test_a_moved_folder_with_old_absolute_paths_serves_its_runs(copy: Path) -> None:
    db = sqlite3.connect(copy / "index.sqlite")
    assert db.execute("SELECT path FROM runs").fetchall() == [("runs/run-000001.h5",)]
    db.execute("UPDATE runs SET path = '/where/it/was/data/runs/run-000001.h5'")  # an old index's row
    db.commit()
    db.close()
    moved = copy.parent / "moved"
    shutil.move(copy, moved)
    with serving(moved) as srv:
        r = srv.http.get("/api/runs/1/data.csv")
        assert r.status_code == 200 and len(r.text.splitlines()) > 1000
        assert srv.http.get("/api/runs/1/data.h5").status_code == 200
    db = sqlite3.connect(moved / "index.sqlite")
    assert db.execute("SELECT path FROM runs").fetchall() == [("runs/run-000001.h5",)]  # migrated
    db.close()


def test_a_corrupt_run_file_is_a_4xx_naming_the_file(copy: Path) -> None:
    path = copy / "runs" / "run-000001.h5"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with serving(copy) as srv:
        for method, url, body in (
            ("GET", "/api/runs/1/data.csv", None),
            ("POST", "/api/runs/1/replay", {"speed": 1.0}),
            ("POST", "/api/calibration/constitutive", {"run_id": 1}),
        ):
            r = srv.http.request(method, url, json=body)
            assert r.status_code in (409, 422), (url, r.status_code, r.text)
            assert "run-000001.h5" in r.json()["detail"] and "cannot be read" in r.json()["detail"], r.text


def test_a_corrupt_calibration_does_not_stop_the_server(copy: Path) -> None:
    cal = copy / RIG_CALIBRATIONS
    (cal / "v1").mkdir(parents=True)
    (cal / "v1" / "calibration.json").write_text(
        json.dumps({"version": 1, "created_s": 1.0, "thermal": None, "constitutive": None, "figures": []})
    )
    (cal / "v2").mkdir()
    bad = cal / "v2" / "calibration.json"
    bad.write_text('{"version": 2, "thermal": {"ambient_C": 2')  # cut short
    (cal / "active.json").write_text(json.dumps({"version": 2}))
    with serving(copy) as srv:
        log = srv.log.read_text()
        assert f"Warning: calibration {bad} is not valid JSON" in log and "rig file's values" in log
        assert srv.http.get("/api/calibration").json()["version"] is None
        health = srv.http.get("/api/health").json()["calibration"]  # said in health, by name
        assert health["version"] is None and str(bad) in health["problem"], health
        assert "rig file's values" in health["problem"]
        versions = srv.http.get("/api/calibration/versions")
        assert versions.status_code == 200, versions.text
        assert [v["version"] for v in versions.json()["data"]] == [1]
        assert srv.http.get("/api/calibration/versions/2").status_code == 404


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Path]:
    where = tmp_path / "tmpfs"
    where.mkdir()
    try:
        p = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(where)],
                           capture_output=True, text=True, timeout=30)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot mount a tmpfs here ({exc}); tests/unit/test_storage.py fakes the error")
    if p.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({p.stderr.strip()}); tests/unit/test_storage.py fakes the error"
        )
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def test_start_up_on_a_full_disk_says_so_and_serves_read_only(
    recorded: Path, tmpfs: Path, tmp_path: Path
) -> None:
    folder = tmpfs / "data"
    shutil.copytree(recorded, folder, ignore=shutil.ignore_patterns("*.log"))
    with (tmpfs / "filler").open("wb") as fh:
        with pytest.raises(OSError):
            while True:
                fh.write(bytes(65536))
                fh.flush()
    with serving(folder, tmp_path) as srv:
        log = srv.log.read_text()
        assert "Warning: storage nearly full: 0.0 MB free" in log and "serving read-only" in log
        assert "Traceback" not in log
        assert srv.http.get("/api/runs").json()["count"] == 1
        assert srv.http.get("/api/runs/1/data.csv").status_code == 200
        storage = srv.http.get("/api/health").json()["storage"]  # said in health, by name
        assert storage["read_only"] and "storage nearly full" in storage["reason"], storage
        assert storage["free_mb"] < storage["min_free_mb"]
