"""The run queue through the API, against a real `smalab serve`: GET /api/queue lists the queued
runs in the order they will start and the run they wait behind; DELETE /api/queue/{id} takes one
off it (it ends stopped, never having run); bad ids are refused with a message, changing nothing."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from tests.server import Server

LONG = {"kind": "steps", "name": "long", "steps": [{"T_C": 40, "hold_s": 600}]}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("queue"), speed=5.0) as srv:
        yield srv


def test_the_queue_lists_what_runs_next_and_a_run_comes_off_it(server: Server) -> None:
    assert server.http.get("/api/queue").json() == {"data": [], "count": 0, "running": None}
    traj = server.upload(LONG)
    first = server.start_run(traj["id"])
    second = server.start_run(traj["id"])
    third = server.start_run(traj["id"])
    assert [second["state"], third["state"]] == ["queued", "queued"]
    q = server.http.get("/api/queue").json()
    assert [r["id"] for r in q["data"]] == [second["id"], third["id"]]  # the order they start in
    assert q["count"] == 2
    assert q["running"] == first["id"]

    r = server.http.delete(f"/api/queue/{second['id']}")
    assert r.status_code == 200, r.text
    assert r.json()["state"] == "stopped"
    assert r.json()["reason"] == "removed from the queue"
    assert [x["id"] for x in server.http.get("/api/queue").json()["data"]] == [third["id"]]
    assert server.http.get(f"/api/runs/{second['id']}").json()["state"] == "stopped"

    # Not queued (removed already, or running): 409 with words, nothing changed.
    for rid, state in ((second["id"], "stopped"), (first["id"], "running")):
        r = server.http.delete(f"/api/queue/{rid}")
        assert r.status_code == 409, r.text
        assert r.json()["detail"] == f"run {rid} is not queued: it is {state}"
    assert server.http.get(f"/api/runs/{first['id']}").json()["state"] == "running"
    # No such run: 404; not an id: 422.
    r = server.http.delete("/api/queue/99999")
    assert r.status_code == 404 and r.json()["detail"] == "no run 99999"
    assert server.http.delete("/api/queue/0").status_code == 422
    assert server.http.delete("/api/queue/x").status_code == 422
    assert [x["id"] for x in server.http.get("/api/queue").json()["data"]] == [third["id"]]

    # The rest of the queue starts when the running one ends.
    server.http.post(f"/api/runs/{first['id']}/stop")
    server.wait_run(first["id"], timeout_s=60)
    server.wait_for(lambda h: h.get("run_id") == third["id"], timeout_s=60)
    assert server.http.get("/api/queue").json()["data"] == []
    server.http.post(f"/api/runs/{third['id']}/stop")
    server.wait_run(third["id"], timeout_s=60)


def test_removing_needs_the_same_origin_proof(server: Server) -> None:
    traj = server.upload(LONG)
    run = server.start_run(traj["id"])
    queued = server.start_run(traj["id"])
    try:
        r = httpx.delete(f"{server.url}/api/queue/{queued['id']}")  # no X-SMA-Lab header
        assert r.status_code == 403, r.text
        assert server.http.get(f"/api/runs/{queued['id']}").json()["state"] == "queued"
    finally:
        server.http.delete(f"/api/queue/{queued['id']}")
        server.http.post(f"/api/runs/{run['id']}/stop")
        server.wait_run(run["id"], timeout_s=60)
