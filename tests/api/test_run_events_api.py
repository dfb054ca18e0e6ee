"""GET /api/runs/{id}/events against a real server: a run's events from its file, each with its
time from the run's start (the panel's run record lists the gain changes from it)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.server import Server, messages, telemetry


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("events"), speed=5.0) as srv:
        yield srv


def events(server: Server, rid: int) -> list[dict[str, Any]]:
    r = server.http.get(f"/api/runs/{rid}/events")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["count"] == len(body["data"])
    return list(body["data"])


def test_a_runs_events_carry_their_run_time(server: Server) -> None:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 300}]})
    run = server.start_run(traj["id"])
    server.wait_for(lambda h: h.get("run_id") == run["id"], timeout_s=60)
    assert server.http.patch("/api/gains", json={"paper": {"kp": 61}}).status_code == 200
    deadline = time.monotonic() + 60  # the file's events are flushed with its rows
    applied: list[dict[str, Any]] = []
    while not applied and time.monotonic() < deadline:
        applied = [e for e in events(server, run["id"]) if e["kind"] == "gains_applied"]
        time.sleep(0.2)
    assert applied, events(server, run["id"])
    assert applied[0]["paper"]["kp"] == 61
    assert applied[0]["run_t_s"] >= 0
    started = next(e for e in events(server, run["id"]) if e["kind"] == "run_started")
    assert started["run_t_s"] == 0
    server.http.post(f"/api/runs/{run['id']}/stop")
    server.wait_run(run["id"])
    assert any(e["kind"] == "run_ended" for e in events(server, run["id"]))
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})


def test_events_of_no_run_are_refused_in_words(server: Server) -> None:
    r = server.http.get("/api/runs/99999/events")
    assert r.status_code == 404 and r.json()["detail"] == "no run 99999"
    assert server.http.get("/api/runs/0/events").status_code == 422


def _key(e: dict[str, Any]) -> str:
    return json.dumps(e, sort_keys=True)


def test_a_running_runs_events_are_whole_at_once(server: Server) -> None:
    """An event emitted just now (a note, a gain change) is in the run's events at once, before
    the recorder flushes it (every 0.5 s), read after read with no duplicate and no gap: each
    read holds the one before as its start (a read while a flush commits counts it once)."""
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 600}]})
    run = server.start_run(traj["id"])
    rid = run["id"]
    server.wait_for(lambda h: h.get("run_id") == rid, timeout_s=60)
    deadline = time.monotonic() + 60  # the first tick recorded: a note at t_s 0 is within the run
    while server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0, "text": "n0"}).status_code != 201:
        assert time.monotonic() < deadline, "no note could be added"
        time.sleep(0.2)
    texts = ["n0"]
    before = events(server, rid)
    gains_seen = 0
    with telemetry(server) as ws:
        for k in range(1, 121):
            if k % 20 == 0:  # a gain change: in the events once the loop's gains_applied is sent
                kp = 50 + k / 20
                assert server.http.patch("/api/gains", json={"paper": {"kp": kp}}).status_code == 200
                end = time.monotonic() + 30
                applied: list[dict[str, Any]] = []
                while not applied and time.monotonic() < end:
                    applied = [m for m in messages(ws, 0.5) if m.get("kind") == "gains_applied"]
                assert applied, "no gains_applied message"
                now = events(server, rid)
                assert [e["paper"]["kp"] for e in now if e["kind"] == "gains_applied"][-1] == kp, now
                gains_seen += 1
            else:
                text = f"n{k}"
                r = server.http.post(f"/api/runs/{rid}/notes", json={"t_s": 0, "text": text})
                assert r.status_code == 201, r.text
                texts.append(text)
                now = events(server, rid)
            assert [e["text"] for e in now if e["kind"] == "note"] == texts  # this one there, each once
            keys = [_key(e) for e in now]
            assert len(set(keys)) == len(keys), "an event twice"
            assert keys[: len(before)] == [_key(e) for e in before], "an event lost or moved"
            before = now
    assert gains_seen == 6
    assert server.http.post(f"/api/runs/{rid}/stop").status_code == 200
    server.wait_run(rid, timeout_s=120)
    final = events(server, rid)  # from the closed file: the same events, then the run's end
    assert [_key(e) for e in final[: len(before)]] == [_key(e) for e in before]
    assert any(e["kind"] == "run_ended" for e in final)
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})
