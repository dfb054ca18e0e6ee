"""The 3D view's replay of a stored run as one timeline (issue 14 §3): seek, pause, speed and
back to live, read back through GET /api/view; a bad time or speed is a 422 that changes nothing."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from tests.server import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("replay"), speed=20.0) as srv:
        yield srv


def test_seek_pause_speed_and_back_to_live(server: Server) -> None:
    traj = server.upload(
        {
            "kind": "steps",
            "name": "two steps",
            "steps": [{"T_C": 45, "hold_s": 10}, {"T_C": 55, "hold_s": 10}],
        }
    )
    run = server.wait_run(server.start_run(traj["id"])["id"])
    assert run["state"] == "complete"
    rid = run["id"]
    r = server.http.post(f"/api/runs/{rid}/replay", json={"t_s": 12.5, "paused": True, "hold": True})
    assert r.status_code == 202, r.text
    v = server.view_when(lambda v: v["replay"] is not None and abs(v["replay"]["t_s"] - 12.5) < 0.01)
    assert v["replaying"] == rid and v["replay"]["paused"] is True and v["replay"]["speed"] == 1.0
    end_s = v["replay"]["end_s"]
    assert 19.0 < end_s < 21.0
    hot = v["wires"][0]["T_C"]
    # paused: it stays there
    time.sleep(0.5)
    assert abs(server.http.get("/api/view").json()["replay"]["t_s"] - 12.5) < 0.01
    # a seek moves what is drawn (the first step is cooler than the second)
    assert server.http.post(f"/api/runs/{rid}/replay", json={"t_s": 5.0}).status_code == 202
    v = server.view_when(lambda v: abs(v["replay"]["t_s"] - 5.0) < 0.01)
    assert v["wires"][0]["T_C"] < hot
    # play at 50x: it reaches the end and holds there, paused
    assert server.http.post(f"/api/runs/{rid}/replay", json={"paused": False, "speed": 50}).status_code == 202
    v = server.view_when(lambda v: v["replay"]["paused"] and v["replay"]["t_s"] >= end_s - 0.01)
    assert v["replaying"] == rid and v["replay"]["speed"] == 50
    # bad times and speeds: 422 with a message, the replay unchanged
    for body in ({"t_s": end_s + 5}, {"t_s": -1}, {"speed": 0}, {"speed": 500}, {"t_s": "soon"},
                 {"t_s": "1"}, {"t_s": True}, {"paused": "yes"}, {"hold": 1}):  # fmt: skip
        bad = server.http.post(f"/api/runs/{rid}/replay", json=body)
        assert bad.status_code == 422, (body, bad.text)
        assert bad.json()["detail"], body
    assert "outside run" in server.http.post(f"/api/runs/{rid}/replay", json={"t_s": end_s + 5}).text
    v = server.http.get("/api/view").json()
    assert v["replaying"] == rid and v["replay"]["t_s"] >= end_s - 0.01
    # back to live
    r = server.http.delete("/api/view/replay")
    assert r.status_code == 200 and r.json()["replaying"] is None and r.json()["replay"] is None


def test_a_replay_without_hold_goes_back_to_live_at_its_end(server: Server) -> None:
    traj = server.upload({"kind": "steps", "steps": [{"T_C": 45, "hold_s": 10}]})
    rid = server.wait_run(server.start_run(traj["id"])["id"])["id"]
    assert server.http.post(f"/api/runs/{rid}/replay", json={"speed": 20}).status_code == 202
    server.view_when(lambda v: v["replaying"] is None and v["replay"] is None)
    assert server.http.post("/api/runs/999999/replay", json={"t_s": 1}).status_code == 404
