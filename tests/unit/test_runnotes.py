"""Notes added to a finished run file (storage/runnotes.py): appended whole, the data untouched,
and a process SIGKILLed while it adds notes never leaves the run's file unreadable or short."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.storage import runfile, runnotes
from smalab.backend.storage.errors import CorruptRunFile


def finished_file(path: Path, rows: int = 20_000) -> None:
    cols = {
        "tick": np.arange(rows, dtype="<u8"),
        "t_s": np.arange(rows) * 0.002,
        "t_traj_s": np.arange(rows) * 0.002,
        "T_meas_C": np.full((rows, 1), 40.0),
        "T_true_C": np.full((rows, 1), np.nan),
        "T_ref_C": np.full((rows, 1), 41.0),
        "width_ms": np.full((rows, 1), 20.0, dtype="<f4"),
        "switch": np.zeros((rows, 1), dtype="u1"),
        "encoder_counts": np.zeros((rows, 1), dtype="<i8"),
    }
    events = [{"kind": "run_started", "tick": 0, "t_s": 0.0, "wall_s": 1.0, "run_id": 1, "seed": None}]
    runfile.write_plain(path, {"run_id": 1, "state": "complete"}, cols, events)


def test_notes_are_appended_and_the_rest_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "run-000001.h5"
    finished_file(path)
    attrs, cols, events = runfile.read(path)
    runnotes.append_events(path, [{"kind": "note", "text": "one"}])
    runnotes.append_events(path, [{"kind": "note", "text": "ü two"}])
    attrs2, cols2, events2 = runfile.read(path)
    assert events2 == [*events, {"kind": "note", "text": "one"}, {"kind": "note", "text": "ü two"}]
    assert attrs2 == attrs
    for k, v in cols.items():
        np.testing.assert_array_equal(cols2[k], v)
    assert runnotes.last_run_time(path) == pytest.approx(19_999 * 0.002)
    assert list(tmp_path.iterdir()) == [path]  # no copy left


def test_a_file_that_is_not_a_run_file_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "run-000002.h5"
    path.write_bytes(b"not hdf5")
    with pytest.raises(CorruptRunFile):
        runnotes.append_events(path, [{"kind": "note", "text": "x"}])
    assert path.read_bytes() == b"not hdf5"
    with pytest.raises(CorruptRunFile):
        runnotes.append_events(tmp_path / "missing.h5", [{"kind": "note", "text": "x"}])


WRITER = """
import sys
from pathlib import Path
from smalab.backend.storage import runnotes
path = Path(sys.argv[1])
print("ready", flush=True)
i = 0
while True:
    runnotes.append_events(path, [{"kind": "note", "text": f"note {i}"}])
    i += 1
"""


def test_a_writer_killed_while_adding_notes_leaves_the_file_whole(tmp_path: Path) -> None:
    path = tmp_path / "run-000003.h5"
    finished_file(path)
    _, cols, _ = runfile.read(path)
    kills = 0
    prev: list[str] = []
    for k in range(12):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        time.sleep(0.05 + 0.037 * k)  # killed at a different point of its copy, write or replace
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        proc.stdout.close()
        kills += 1
        _, cols2, events = runfile.read(path)  # readable every time
        for name, v in cols.items():
            np.testing.assert_array_equal(cols2[name], v)
        texts = [e["text"] for e in events if e.get("kind") == "note"]
        new = texts[len(prev) :]
        assert texts[: len(prev)] == prev  # the notes before are all there
        assert new == [f"note {i}" for i in range(len(new))]  # this writer's, whole, in order
        prev = texts
    assert kills == 12 and len(prev) > 12, len(prev)  # the writers did add notes between kills
    assert all(e["kind"] in ("run_started", "note") for e in runfile.read_events(path))


def test_a_copy_a_killed_note_left_is_removed_when_the_storage_opens(tmp_path: Path) -> None:
    from smalab.backend.storage.index import Index

    runs = tmp_path / "runs"
    runs.mkdir()
    path = runs / "run-000001.h5"
    finished_file(path)
    (runs / "run-000001.h5.note").write_bytes(path.read_bytes()[:5000])  # a copy cut short by a kill
    Index(tmp_path / "index.sqlite").close()
    assert sorted(p.name for p in runs.iterdir()) == ["run-000001.h5"]
    assert len(runfile.read(path)[1]["tick"]) == 20_000  # the run file itself untouched
