"""GET /api/runs/{id}/events against a real server: a run's events from its file, each with its
time from the run's start (the panel's run record lists the gain changes from it)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.server import Server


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
