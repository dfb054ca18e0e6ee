"""The run file's tail journal: a writer SIGKILLed between two flushes loses none of the rows
or events it was given; `repair` puts them in the file once each and says the server was lost."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

from smalab.backend.instrument import run_recovery
from smalab.backend.loop.ring import row_dtype
from smalab.backend.storage import runfile
from smalab.backend.storage.errors import CorruptRunFile
from smalab.backend.storage.index import Index
from smalab.backend.storage.runfile.journal import Journal, _record, read_tail
from smalab.backend.storage.runfile.superblock import left_open_for_write, lookup3

# A writer given 3000 rows and an event, flushed, then 700 rows and two events more, then
# SIGKILLed by itself before its next flush (at a flush it would have written them).
KILLED = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path
    import numpy as np
    from smalab.backend.loop.ring import row_dtype
    from smalab.backend.storage import runfile

    def rows(start, n):
        r = np.zeros(n, dtype=row_dtype(2))
        r["tick"] = np.arange(start, start + n)
        r["wall_s"] = 1e9 + r["tick"] * 0.002
        r["run_id"] = 1
        r["T_meas_C"] = r["tick"][:, None] * 0.01
        return r

    w = runfile.RunWriter(Path(sys.argv[1]), 2, {"run_id": 1}, 100, 0.002, min_free_mb=0)
    w.append(rows(100, 3000))
    w.event({"kind": "run_started", "tick": 100, "t_s": 0.2})
    w.flush()
    w.append(rows(3100, 300))
    w.event({"kind": "gains_applied", "tick": 3200})
    w.append(rows(3400, 400))
    w.event({"kind": "note", "tick": 3700, "text": "é"})
    if sys.argv[2] == "twice":  # killed after the file's flush, before the journal's truncation
        w._journal.clear = lambda: os.kill(os.getpid(), signal.SIGKILL)
        w.flush()
    if sys.argv[2] == "gap":  # rows in the journal that do not follow on: not this writer's
        w._journal.rows(rows(3900, 50))
        w._journal.event(9, b'{"kind": "stray"}')
    if sys.argv[2].startswith("close"):  # killed writing a closed run's final attributes
        from smalab.backend.storage.runfile import writer

        def kill(*args):
            os.kill(os.getpid(), signal.SIGKILL)

        if sys.argv[2] == "close-attrs":  # every attribute written and flushed: the kill in `ended`
            writer.ended = lambda f: (f.flush(), kill())
        else:  # the file just opened for them: none written
            writer.put_attr = kill
        w.close({"state": "stopped", "reason": "stopped by the user", "start_s": 0.2})
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def _killed_writer(tmp_path: Path, how: str) -> Path:
    path = tmp_path / "run-000001.h5"
    script = tmp_path / "killed.py"
    script.write_text(KILLED)
    cmd = [sys.executable, str(script), str(path), how]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == -9, p.stderr[-2000:]
    return path


def test_a_writer_killed_between_flushes_loses_no_row_or_event(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "once")
    _, cols, events = runfile.read(path)  # the file alone: what its last flush had
    assert len(cols["tick"]) == 3000 and len(events) == 1
    replayed = runfile.repair(path, {"state": "incomplete"}, "the server is gone")
    assert replayed == 700
    attrs, cols, events = runfile.read(path)
    assert attrs["state"] == "incomplete"
    assert np.array_equal(cols["tick"], np.arange(100, 3800))
    assert np.allclose(cols["t_s"], (cols["tick"] - 100) * 0.002)
    assert np.allclose(cols["T_meas_C"][:, 1], cols["tick"] * 0.01)
    assert [e["kind"] for e in events] == ["run_started", "gains_applied", "note", runfile.LOST_KIND]
    assert events[2]["text"] == "é"
    lost = events[-1]
    assert lost["tick"] == 3799 and lost["t_s"] == 3799 * 0.002 and lost["text"] == "the server is gone"
    assert lost["wall_s"] == 1e9 + 3799 * 0.002
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed.py", path.name]  # journal, reserve gone


def test_rows_in_both_the_file_and_the_journal_are_taken_once(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "twice")
    _, cols, events = runfile.read(path)
    assert len(cols["tick"]) == 3700 and len(events) == 3  # flushed: the journal still has them
    tail = read_tail(runfile.journal_path(path))
    assert tail is not None and sum(len(r) for r in tail.rows) == 700 and len(tail.events) == 2
    assert runfile.repair(path, {"state": "incomplete"}) == 0
    _, cols, events = runfile.read(path)
    assert np.array_equal(cols["tick"], np.arange(100, 3800))
    assert [e["kind"] for e in events] == ["run_started", "gains_applied", "note"]  # no note: no event


def test_a_journal_cut_short_keeps_its_whole_records(tmp_path: Path) -> None:
    path = tmp_path / "run-000001.h5"
    journal = runfile.journal_path(path)
    j = Journal(path, 0, 0.002, 0)
    r = np.zeros(10, dtype=row_dtype(1))
    r["tick"] = np.arange(10)
    j.rows(r)
    j.rows(r[:5])
    data = journal.read_bytes()
    journal.write_bytes(data[:-3])  # the last record cut (a disk full mid-write)
    tail = read_tail(journal)
    assert tail is not None and [len(x) for x in tail.rows] == [10]
    j.clear()
    tail = read_tail(journal)
    assert tail is not None and tail.rows == [] and tail.tick_s == 0.002
    j.close()
    assert not journal.exists()


def test_a_garbled_journal_record_ends_the_replay(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "once")
    journal = runfile.journal_path(path)
    data = bytearray(journal.read_bytes())
    note = len(
        _record(
            b"E", (2).to_bytes(4, "little") + json.dumps({"kind": "note", "tick": 3700, "text": "é"}).encode()
        )
    )
    data[-note - 200 : -note - 100] = bytes(range(100))  # inside the 400 rows' record: random bytes
    journal.write_bytes(bytes(data))
    assert runfile.repair(path, {"state": "incomplete"}, "the server is gone") == 300  # up to the bad one
    _, cols, events = runfile.read(path)
    assert np.array_equal(cols["tick"], np.arange(100, 3400))
    assert [e["kind"] for e in events] == ["run_started", "gains_applied", runfile.LOST_KIND]


def test_journal_rows_and_events_past_a_gap_are_not_replayed(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "gap")
    assert runfile.repair(path, {"state": "incomplete"}) == 700  # not the 50 from tick 3900 on
    _, cols, events = runfile.read(path)
    assert np.array_equal(cols["tick"], np.arange(100, 3800))
    assert [e["kind"] for e in events] == ["run_started", "gains_applied", "note"]  # not the 10th


HEADER = json.dumps({"tick0": 100, "tick_s": 0.002, "n_joints": 0}).encode()


@pytest.mark.parametrize(
    "records",
    [
        [(b"H", b"{tick0: 1}")],  # not JSON
        [(b"H", b"[1, 2, 3]")],  # JSON, not an object
        [(b"H", b'{"tick0": 1}')],  # keys missing
        [(b"H", b'{"tick0": "x", "tick_s": 0.002, "n_joints": 0}')],  # not a number
        [(b"H", b"\xff\xfe{}")],  # not UTF-8
        [(b"H", HEADER), (b"D", b'[["tick", "<zz"]]')],  # not a dtype
        [(b"H", HEADER), (b"D", b'{"tick": 1}')],  # not a dtype's descr
        [(b"H", HEADER), (b"D", b'[["wall_s", "<f8"]]')],  # rows without a tick
        [(b"E", b"\0\0\0\0{}")],  # no header
    ],
)
def test_a_journal_that_does_not_parse_is_dropped_and_the_file_repaired(
    tmp_path: Path, records: list[tuple[bytes, bytes]]
) -> None:
    path = _killed_writer(tmp_path, "once")
    journal = runfile.journal_path(path)
    journal.write_bytes(b"".join(_record(kind, payload) for kind, payload in records))
    assert runfile.repair(path, {"state": "incomplete"}, "the server is gone") == 0
    attrs, cols, events = runfile.read(path)
    assert attrs["state"] == "incomplete" and len(cols["tick"]) == 3000
    assert [e["kind"] for e in events] == ["run_started", runfile.LOST_KIND]
    assert "journal was unreadable" in events[-1]["text"]
    assert not journal.exists()


def test_a_journal_without_crcs_is_dropped(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "once")
    journal = runfile.journal_path(path)
    journal.write_bytes(b"H" + len(HEADER).to_bytes(4, "little") + HEADER)  # the format before the CRCs
    assert runfile.repair(path, {"state": "incomplete"}, "the server is gone") == 0
    assert "journal was unreadable" in runfile.read(path)[2][-1]["text"] and not journal.exists()


def test_a_journal_that_is_a_folder_does_not_fail_the_repair(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "once")
    journal = runfile.journal_path(path)
    journal.unlink()
    journal.mkdir()
    assert runfile.repair(path, {"state": "incomplete"}, "the server is gone") == 0
    attrs, cols, events = runfile.read(path)
    assert attrs["state"] == "incomplete" and len(cols["tick"]) == 3000
    assert "journal was unreadable" in events[-1]["text"]


def test_a_writer_killed_writing_its_final_attributes_leaves_a_file_repair_reads(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "close-attrs")
    with pytest.raises(CorruptRunFile, match="not already open for SWMR"):  # flagged by a plain writer
        runfile.read(path)
    assert runfile.repair(path, {"state": "incomplete", "reason": "lost"}, "the server is gone") == 0
    attrs, cols, events = runfile.read(path)
    assert attrs["state"] == "stopped" and attrs["reason"] == "stopped by the user"  # the run it was
    assert np.array_equal(cols["tick"], np.arange(100, 3800))
    assert [e["kind"] for e in events] == ["run_started", "gains_applied", "note"]  # not lost: it ended
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed.py", path.name]


def test_a_writer_killed_as_it_opened_the_closed_file_is_repaired_as_incomplete(tmp_path: Path) -> None:
    path = _killed_writer(tmp_path, "close-open")
    with pytest.raises(CorruptRunFile):
        runfile.read(path)
    runfile.repair(path, {"state": "incomplete", "reason": "lost"}, "the server is gone")
    attrs, cols, events = runfile.read(path)
    assert attrs["state"] == "incomplete" and attrs["reason"] == "lost"
    assert np.array_equal(cols["tick"], np.arange(100, 3800))
    assert events[-1]["kind"] == runfile.LOST_KIND


def _recovered(tmp_path: Path, state: str = "running") -> tuple[Index, int]:
    """Run 1 in an index, `state` as a killed server left it, then the start-up's recovery."""
    index = Index(tmp_path / "index.sqlite")
    tid = index.add_trajectory(None, "steps", 2.0, {"kind": "steps", "steps": [{"T_C": 35.0, "hold_s": 2.0}]})
    rid = index.add_run(tid, "paper", 0, False, 2.0, {}, lambda r: tmp_path / f"run-{r:06d}.h5")
    index.update_run(rid, state=state)
    run_recovery.recover(index, lambda _: None)
    return index, rid


def test_recovery_reports_a_run_killed_as_its_file_closed_as_the_stopped_run_it_was(tmp_path: Path) -> None:
    _killed_writer(tmp_path, "close-attrs")
    index, rid = _recovered(tmp_path)
    run = index.run(rid)
    assert run is not None and (run.state, run.reason) == ("stopped", "stopped by the user")
    index.close()


def test_recovery_of_a_run_killed_before_its_file_was_made(tmp_path: Path) -> None:
    journal = runfile.journal_path(tmp_path / "run-000001.h5")
    journal.write_bytes(_record(b"H", HEADER))  # its file lost, say: nothing to replay it into
    index, rid = _recovered(tmp_path)
    run = index.run(rid)
    assert run is not None and run.state == "incomplete"
    assert run.reason == "the server stopped before the run's file was made"
    assert not journal.exists()
    index.close()


def test_the_superblock_checksum_is_libhdf5s(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    with h5py.File(path, "w", libver=runfile.LIBVER) as f:
        f.attrs["x"] = 1
    head = path.read_bytes()[:48]
    assert head[8] in (2, 3) and lookup3(head[:44]) == int.from_bytes(head[44:48], "little")
    assert not left_open_for_write(path)
