"""A recording run's events read whole (`RunWriter.events`): the file's and the buffered, in
order, while another thread adds and flushes; a read racing a flush counts each event once."""

from __future__ import annotations

import threading
from pathlib import Path

from smalab.backend.storage import runfile
from tests.unit.test_run_files import W, attrs, rows


def test_events_are_the_files_then_the_buffered_ones(tmp_path: Path) -> None:
    w = runfile.RunWriter(tmp_path / "run.h5", W, attrs(), 0, 0.002, min_free_mb=0)
    w.event({"kind": "run_started", "tick": 0})
    assert w.events() == [{"kind": "run_started", "tick": 0}] and w.n_events == 0  # none flushed yet
    w.flush()
    w.event({"kind": "note", "text": "a"})
    assert w.n_events == 1
    assert [e["kind"] for e in w.events()] == ["run_started", "note"]
    assert [e["kind"] for e in runfile.read_events(w.path)] == ["run_started"]  # the file alone
    w.close({"state": "complete"})
    assert [e["kind"] for e in runfile.read_events(w.path)] == ["run_started", "note"]
    assert [e["kind"] for e in w.events()] == ["run_started", "note"]  # closed: all in the file


def test_reads_racing_flushes_see_every_event_once_in_order(tmp_path: Path) -> None:
    w = runfile.RunWriter(tmp_path / "run.h5", W, attrs(), 0, 0.002, min_free_mb=0)
    n = 600
    done = threading.Event()
    reads: list[list[int]] = []

    def record() -> None:  # the pump: an event and a few rows at a time, flushed often
        for k in range(n):
            w.event({"kind": "note", "k": k})
            w.append(rows(5, start=5 * k))
            if k % 3 == 0:
                w.flush()
        w.flush()
        done.set()

    writer = threading.Thread(target=record)
    writer.start()
    while not done.is_set():
        reads.append([e["k"] for e in w.events()])
    writer.join()
    reads.append([e["k"] for e in w.events()])
    w.close({"state": "complete"})
    assert len(reads) > 10, "the reader hardly ran"
    for got in reads:  # each read: the events so far, from the first, none twice, none left out
        assert got == list(range(len(got)))
    assert reads[-1] == list(range(n))
    assert [e["k"] for e in runfile.read_events(w.path)] == list(range(n))
