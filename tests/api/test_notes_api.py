"""POST /api/runs/{id}/notes against a real server (issue 14 §2): a note at a run time of a
running or a finished run is stored with the run's events and in its HDF5 file (read back from
the file on disk); a bad note is refused with a message and changes nothing."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smalab.backend.storage import runfile
from smalab.backend.storage.errors import CorruptRunFile
from tests.server import Server, messages, telemetry


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("notes"), speed=5.0) as srv:
        yield srv


def events(server: Server, rid: int) -> list[dict[str, Any]]:
    r = server.http.get(f"/api/runs/{rid}/events")
    assert r.status_code == 200, r.text
    return list(r.json()["data"])


def notes_of(server: Server, rid: int) -> list[dict[str, Any]]:
    return [e for e in events(server, rid) if e["kind"] == "note"]


def file_events(path: Path, timeout_s: float = 30.0) -> list[dict[str, Any]]:
    """The run file's events, read from the file itself (again while the server holds its lock)."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            return runfile.read_events(path)
        except CorruptRunFile as exc:
            if "unable to lock file" not in str(exc) or time.monotonic() > end:
                raise
        time.sleep(0.1)


def run_file(server: Server, rid: int) -> Path:
    return server.storage / "runs" / f"run-{rid:06d}.h5"


def start(server: Server, hold_s: float = 300) -> dict[str, Any]:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": hold_s}]})
    run = server.start_run(traj["id"])
    server.wait_for(lambda h: h.get("run_id") == run["id"], timeout_s=60)
    return run


def test_a_note_on_a_running_run_is_in_its_events_and_its_file(server: Server) -> None:
    run = start(server)
    rid = run["id"]
    # A time the run has not reached yet is refused; once it has, the note is kept.
    deadline = time.monotonic() + 60
    r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0.5, "text": "x"})
    while r.status_code in (409, 422) and time.monotonic() < deadline:
        assert "not within run" in r.text or "is starting" in r.text, r.text
        time.sleep(0.2)
        r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0.5, "text": "x"})
    assert r.status_code == 201, r.text
    r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0.25, "text": "sample slipped"})
    assert r.status_code == 201, r.text
    note = r.json()
    assert note["kind"] == "note" and note["text"] == "sample slipped"
    assert abs(note["run_t_s"] - 0.25) < 0.01
    deadline = time.monotonic() + 60  # flushed with the run's rows
    while time.monotonic() < deadline and not any(
        n["text"] == "sample slipped" for n in notes_of(server, rid)
    ):
        time.sleep(0.2)
    stored = next(n for n in notes_of(server, rid) if n["text"] == "sample slipped")
    assert abs(stored["run_t_s"] - 0.25) < 0.01
    server.http.post(f"/api/runs/{rid}/stop")
    server.wait_run(rid)
    server.wait_for(lambda h: h.get("run_id") is None, timeout_s=60)
    on_disk = [e for e in file_events(run_file(server, rid)) if e.get("kind") == "note"]
    assert [e["text"] for e in on_disk] == ["x", "sample slipped"]


def test_a_note_on_a_finished_run_is_added_to_its_file_and_its_data_kept(server: Server) -> None:
    run = start(server, hold_s=2)
    rid = run["id"]
    server.wait_run(rid, timeout_s=120)  # ended in the index: its figures and derived columns written
    path = run_file(server, rid)
    attrs, cols, before = runfile.read(path)
    r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 1.0, "text": "after the fact"})
    assert r.status_code == 201, r.text
    attrs2, cols2, after = runfile.read(path)
    assert after[: len(before)] == before
    assert [e["text"] for e in after[len(before) :]] == ["after the fact"]
    assert attrs2 == attrs  # nothing else changed
    assert cols2.keys() == cols.keys()
    for k, v in cols.items():
        np.testing.assert_array_equal(cols2[k], v)  # every row kept (NaN where NaN)
    assert not path.with_name(path.name + ".note").exists()
    assert [n["text"] for n in notes_of(server, rid)] == ["after the fact"]
    assert abs(notes_of(server, rid)[0]["run_t_s"] - 1.0) < 0.01


def test_a_note_is_sent_to_every_websocket_client(server: Server) -> None:
    run = start(server, hold_s=2)
    rid = run["id"]
    server.wait_run(rid, timeout_s=120)
    with telemetry(server) as ws:
        r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 1.5, "text": "seen by all"})
        assert r.status_code == 201, r.text
        deadline = time.monotonic() + 30
        got: list[dict[str, Any]] = []
        while not got and time.monotonic() < deadline:
            got = [x for x in messages(ws, 1.0) if x.get("kind") == "note"]
    assert got, "no note message"
    assert got[0]["type"] == "run_event" and got[0]["run_id"] == rid
    assert got[0]["data"]["text"] == "seen by all" and abs(got[0]["data"]["run_t_s"] - 1.5) < 0.01


def test_bad_notes_are_refused_in_words_and_change_nothing(server: Server) -> None:
    run = start(server, hold_s=2)
    rid = run["id"]
    server.wait_run(rid, timeout_s=120)
    before = file_events(run_file(server, rid))
    cases: list[tuple[dict[str, Any], int, str]] = [
        ({"t_s": 1.0, "text": ""}, 422, "text"),
        ({"t_s": 1.0, "text": "   "}, 422, "needs some text"),
        ({"t_s": 1.0, "text": "x" * 2001}, 422, "2000"),
        ({"t_s": -1, "text": "before"}, 422, "t_s"),
        ({"t_s": 1e6, "text": "long after"}, 422, "not within run"),
        ({"text": "no time"}, 422, "t_s"),
        ({"t_s": 1.0, "text": "x", "extra": 1}, 422, "extra"),
        ({"t_s": "1", "text": "a string time"}, 422, "t_s"),
        ({"t_s": True, "text": "a true time"}, 422, "t_s"),
    ]
    for body, status, words in cases:
        r = server.http.post(f"/api/runs/{rid}/notes", json=body)
        assert r.status_code == status, (body, r.text)
        assert words in r.text, (body, r.text)
    r = server.http.post("/api/runs/9999/notes", json={"t_s": 0, "text": "nowhere"})
    assert r.status_code == 404 and "no run 9999" in r.text
    assert file_events(run_file(server, rid)) == before


def test_a_note_on_a_finished_run_whose_file_is_gone_says_so_and_changes_nothing(server: Server) -> None:
    run = start(server, hold_s=2)
    rid = run["id"]
    server.wait_run(rid, timeout_s=120)
    path = run_file(server, rid)
    moved = path.with_name("moved-away.h5")
    path.rename(moved)  # as an operator tidying the folder by hand might
    try:
        before = server.http.get(f"/api/runs/{rid}").json()
        r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 1.0, "text": "too late"})
        assert r.status_code == 404, r.text
        assert r.json()["detail"] == f"run {rid}'s file {path.name} is missing: the note was not kept", r.text
        assert "never" not in r.text
        assert str(path.parent) not in r.text  # the server's folders are not said to a client
        r = server.http.get(f"/api/runs/{rid}/events")  # not an empty list: the events are not there
        assert r.status_code == 404 and f"{path.name} is missing" in r.text, r.text
        assert not path.exists() and not path.with_name(path.name + ".note").exists()  # nothing made
        assert server.http.get(f"/api/runs/{rid}").json() == before
    finally:
        moved.rename(path)
    assert [n["text"] for n in notes_of(server, rid)] == []


def test_a_note_on_a_run_that_never_started_is_refused_in_words(server: Server) -> None:
    run = start(server)  # a long run, so the next one queues behind it
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 2}]})
    queued = server.start_run(traj["id"])
    assert server.http.delete(f"/api/queue/{queued['id']}").status_code == 200
    r = server.http.post(f"/api/runs/{queued['id']}/notes", json={"t_s": 0, "text": "x"})
    assert r.status_code == 409 and "never started" in r.text, r.text
    server.http.post(f"/api/runs/{run['id']}/stop")
    server.wait_run(run["id"])
