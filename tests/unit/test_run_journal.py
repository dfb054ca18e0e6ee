"""The run file's tail journal: a writer SIGKILLed between two flushes loses none of the rows
or events it was given; `repair` puts them in the file once each and says the server was lost."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from smalab.backend.loop.ring import row_dtype
from smalab.backend.storage import runfile
from smalab.backend.storage.runfile.journal import Journal, read_tail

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
