"""Runs of per-wire programs and gain changes through a real `smalab serve`
(real HTTP): a two-wire run with a trajectory and controller per wire, its CSV
and HDF5 per wire; 1000 PATCHes during a run, each in the run's file and the
last one in force; sequential and concurrent PATCH read-back (issue 13 §3)."""

from __future__ import annotations

import csv
import io
import json
import threading
from collections.abc import Iterator

import h5py
import numpy as np
import pytest

from tests.server import Server

WAIT_S = 300.0


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("wires"), speed=20.0, args=("--wires", "2")) as srv:
        yield srv


def _events(server: Server, rid: int) -> list[dict[str, object]]:
    with h5py.File(io.BytesIO(server.http.get(f"/api/runs/{rid}/data.h5").content)) as f:
        return [json.loads(e.rstrip(b"\0")) for e in f["events"][:]]


def test_a_two_wire_run_with_its_own_program_per_wire(server: Server) -> None:
    a = server.upload({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 60}]})
    b = server.upload({"kind": "table", "t_s": [0, 10, 24], "values": [30, 30, 38]})
    body = {"wires": [{"wire": 0, "trajectory_id": a["id"], "controller": "paper"},
                      {"wire": 1, "trajectory_id": b["id"], "controller": "model"}], "seed": 1}  # fmt: skip
    r = server.http.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    run = r.json()
    assert [(w["trajectory_id"], w["controller"]) for w in run["wires"]] == [
        (a["id"], "paper"),
        (b["id"], "model"),
    ]
    done = server.wait_run(run["id"], WAIT_S)
    assert done["state"] == "complete", done["reason"]
    assert [m["kind"] for m in done["metrics"]] == ["steps", "table"]
    rows = list(csv.DictReader(io.StringIO(server.http.get(f"/api/runs/{run['id']}/data.csv").text)))
    assert {"T_ref_C", "T_meas_C", "T_ref_C_1", "T_meas_C_1", "width_ms_1"} <= set(rows[0])
    assert max(float(x["T_ref_C"]) for x in rows) == 35.0 and max(float(x["T_ref_C_1"]) for x in rows) > 36.5
    with h5py.File(io.BytesIO(server.http.get(f"/api/runs/{run['id']}/data.h5").content)) as f:
        assert f["T_meas_C"].shape[1] == 2
        progs = json.loads(f.attrs["programs"])
        assert [p["controller"] for p in progs] == ["paper", "model"]
        assert np.nanmax(f["T_ref_C"][:, 1]) > 36.5


def test_a_held_off_wire_and_bad_programs(server: Server) -> None:
    a = server.upload({"kind": "steps", "steps": [{"T_C": 33, "hold_s": 10}]})
    r = server.http.post("/api/runs", json={"wires": [{"wire": 1, "trajectory_id": a["id"]}]})
    assert r.status_code == 201, r.text
    done = server.wait_run(r.json()["id"], WAIT_S)
    assert done["state"] == "complete" and done["wires"][0]["controller"] == "off"
    assert done["metrics"][0]["kind"] == "off" and done["metrics"][1]["kind"] == "steps"
    before = server.http.get("/api/runs").json()["count"]
    for body, status in (
        ({"wires": [{"wire": 0, "trajectory_id": None}]}, 422),  # every wire held off
        ({"wires": [{"wire": 2, "trajectory_id": a["id"]}]}, 422),  # no such wire
        ({"wires": [{"wire": 0, "trajectory_id": 999}]}, 404),
        ({"trajectory_id": a["id"], "wires": [{"wire": 0, "trajectory_id": a["id"]}]}, 422),  # both forms
    ):
        r = server.http.post("/api/runs", json=body)
        assert r.status_code == status, r.text
    assert server.http.get("/api/runs").json()["count"] == before


def test_1000_gain_changes_during_a_run_are_each_in_its_file(server: Server) -> None:
    long = server.upload({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 3000}]})
    run = server.start_run(long["id"], seed=2)
    kps = [round(40.0 + k * 0.01, 2) for k in range(1000)]
    for kp in kps:
        r = server.http.patch("/api/gains", json={"paper": {"kp": kp}})
        assert r.status_code == 200 and r.json()["paper"]["kp"] == kp
    assert server.http.get("/api/gains").json()["paper"]["kp"] == kps[-1]
    end = server.http.get("/api/gains").json()
    for _ in range(300):  # the loop applies the newest at the next PWM period
        if end["applied"]["paper"]["kp"] == kps[-1]:
            break
        threading.Event().wait(0.1)
        end = server.http.get("/api/gains").json()
    assert end["applied"]["paper"]["kp"] == kps[-1]
    server.http.post(f"/api/runs/{run['id']}/stop")
    server.wait_run(run["id"], WAIT_S)
    changes = [e for e in _events(server, run["id"]) if e["kind"] == "gains_changed"]
    assert [c["paper"]["kp"] for c in changes] == kps  # type: ignore[index]
    assert all(isinstance(c["applied_tick"], int) and c["requested_wall_s"] for c in changes)
    assert changes[-1]["superseded"] is False
    server.http.patch("/api/gains", json={"paper": {"kp": 55}})


def test_sequential_and_concurrent_patches_read_back(server: Server) -> None:
    for k in range(30):  # each of kp, kd, ki_coeff in turn: none lost
        server.http.patch("/api/gains", json={"paper": {"kp": 50 + k}})
        server.http.patch("/api/gains", json={"paper": {"kd": 0.5 + k}})
        server.http.patch("/api/gains", json={"paper": {"ki_coeff": 0.001}})
        got = server.http.get("/api/gains").json()["paper"]
        assert (got["kp"], got["kd"], got["ki_coeff"]) == (50 + k, 0.5 + k, 0.001)

    errors: list[str] = []

    def one(field: str, value: float) -> None:
        r = server.http.patch("/api/gains", json={"paper": {field: value}})
        if r.status_code != 200:
            errors.append(r.text)

    for k in range(20):  # concurrent pairs on different fields: both kept
        t1 = threading.Thread(target=one, args=("kp", 60.0 + k))
        t2 = threading.Thread(target=one, args=("kt", 1.0 + k))
        t1.start(), t2.start()
        t1.join(), t2.join()
        got = server.http.get("/api/gains").json()["paper"]
        assert (got["kp"], got["kt"]) == (60.0 + k, 1.0 + k)
    assert not errors
