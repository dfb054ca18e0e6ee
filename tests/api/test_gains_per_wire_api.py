"""PATCH /api/gains with "wire": a change for one wire's program during a run, through a
real `smalab serve --wires 2`; recorded in the run's file (gains_changed with its wire)
and refused in words when there is no run, no such wire, or the wire is held off."""

from __future__ import annotations

import io
import json
import time
from collections.abc import Iterator
from typing import Any

import h5py
import pytest

from tests.server import Server

WAIT_S = 120.0
LONG = {"kind": "steps", "steps": [{"T_C": 32, "hold_s": 2000}]}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("gains-wire"), speed=20.0, args=("--wires", "2")) as srv:
        yield srv


def _running(server: Server, rid: int) -> None:
    """Wait until the loop runs it (its file open): a change for one wire needs its program."""
    end = time.monotonic() + 60.0
    while time.monotonic() < end:
        run = server.http.get(f"/api/runs/{rid}").json()
        if run["state"] == "running" and run["started_s"] is not None:
            return
        assert run["state"] == "queued", run
        time.sleep(0.1)
    raise TimeoutError(f"run {rid} did not start")


def _events(server: Server, rid: int) -> list[dict[str, Any]]:
    with h5py.File(io.BytesIO(server.http.get(f"/api/runs/{rid}/data.h5").content)) as f:
        return [json.loads(e.rstrip(b"\0")) for e in f["events"][:]]


def test_one_wires_gains_change_during_a_run_and_is_in_its_file(server: Server) -> None:
    before = server.http.get("/api/gains").json()
    r = server.http.patch("/api/gains", json={"wire": 1, "paper": {"kp": 61}})
    assert r.status_code == 409 and "no run" in r.json()["detail"], r.text
    assert server.http.get("/api/gains").json() == before  # refused: nothing changed

    traj = server.upload(LONG)
    body = {"wires": [{"wire": w, "trajectory_id": traj["id"]} for w in (0, 1)], "seed": 5}
    run = server.http.post("/api/runs", json=body).json()
    _running(server, run["id"])

    r = server.http.patch("/api/gains", json={"wire": 5, "paper": {"kp": 61}})
    assert r.status_code == 422 and "wire 5" in r.json()["detail"], r.text
    r = server.http.patch("/api/gains", json={"wire": 1, "paper": {"kp": 61}})
    assert r.status_code == 200, r.text
    assert r.json()["paper"]["kp"] == before["paper"]["kp"]  # every wire's request unchanged
    r = server.http.patch("/api/gains", json={"wire": 1, "paper": {"kd": 40000}})  # merged over kp 61
    assert r.status_code == 200, r.text

    end = time.monotonic() + 30.0
    while time.monotonic() < end:  # both applied at a period boundary (about 0.2 s of rig time)
        time.sleep(0.5)
        assert server.http.get(f"/api/runs/{run['id']}").json()["state"] == "running"
        if len([e for e in _events(server, run["id"]) if e["kind"] == "gains_changed"]) >= 2:
            break
    server.http.post(f"/api/runs/{run['id']}/stop")
    assert server.wait_run(run["id"], WAIT_S)["state"] == "stopped"

    events = _events(server, run["id"])
    changes = [e for e in events if e["kind"] == "gains_changed"]
    assert [c["wire"] for c in changes] == [1, 1], changes
    assert changes[0]["paper"]["kp"] == 61 and changes[1]["paper"]["kp"] == 61
    assert changes[1]["paper"]["kd"] == 40000 and changes[0]["paper"]["kd"] == before["paper"]["kd"]
    assert all(c["applied_tick"] >= 0 for c in changes)
    applied = [e for e in events if e["kind"] == "gains_applied" and e.get("wire") == 1]
    assert applied and applied[-1]["paper"]["kp"] == 61
    # "applied" is every wire's: still the run's own.
    assert server.http.get("/api/gains").json()["applied"]["paper"]["kp"] == before["paper"]["kp"]


def test_a_held_off_wire_has_no_gains_to_change(server: Server) -> None:
    traj = server.upload(LONG)
    body = {"wires": [{"wire": 0, "trajectory_id": traj["id"]}, {"wire": 1, "trajectory_id": None}]}
    run = server.http.post("/api/runs", json=body).json()
    _running(server, run["id"])
    r = server.http.patch("/api/gains", json={"wire": 1, "model": {"lead_s": 0.3}})
    assert r.status_code == 422 and "held off" in r.json()["detail"], r.text
    assert server.http.patch("/api/gains", json={"wire": 0, "model": {"lead_s": 0.3}}).status_code == 200
    server.http.post(f"/api/runs/{run['id']}/stop")
    assert server.wait_run(run["id"], WAIT_S)["state"] == "stopped"
