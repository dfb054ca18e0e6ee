"""A tip path as a joint run's input through a real `smalab serve --rig rigs/sim-cannula.toml`:
the waypoints (mm) solved for the joints' angles by least-squares IK within their ranges
(kinematics.joint_tables), planned (`POST /api/plans`) and run (`POST /api/runs`) as an angle
trajectory; a waypoint out of reach refused in words naming it, nothing started (issue 11 §4)."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path

import pytest

from smalab.backend.planning.kinematics import tip_pose
from smalab.backend.rigfile import load_rig_file
from smalab.backend.rigfile_joints import cannula_of
from tests.server import Server

WAIT_S = 600.0  # a busy 2-core machine: the sim clock slows rather than the test failing
RIG = Path(__file__).resolve().parents[2] / "rigs" / "sim-cannula.toml"
ANGLES = [(0.0, 0.0), (4.0, 0.0), (8.0, 0.0), (8.0, 0.0)]  # deg: joint 0 bends to 8°, joint 1 straight
T_S = [0.0, 10.0, 20.0, 30.0]


def _waypoints() -> list[list[float]]:
    c = cannula_of(load_rig_file(RIG).file)
    assert c is not None
    return [[round(v, 3) for v in tip_pose(c.cannula, list(q))[:2]] for q in ANGLES]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("tip"), speed=20.0, args=("--rig", str(RIG))) as srv:
        yield srv


def test_a_tip_path_is_planned_and_run_as_joint_angles(server: Server) -> None:
    tip = {"waypoints_mm": _waypoints(), "t_s": T_S, "sample_s": 1.0}
    r = server.http.post("/api/plans", json={"tip_path": tip})
    assert r.status_code == 200, r.text
    p = r.json()
    ref0 = [v for v in p["joints"][0]["angle_ref_deg"] if v is not None]
    ref1 = [v for v in p["joints"][1]["angle_ref_deg"] if v is not None]
    assert max(ref0) == pytest.approx(8.0, abs=0.1)  # the IK gives back the angles of the path
    assert max(abs(v) for v in ref1) < 0.2
    assert [j["min_switches"] for j in p["joints"]] == [0, 0]

    r = server.http.post("/api/runs", json={"joints": {"tip_path": tip}, "controller": "model", "seed": 1})
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["joint_run"]["trajectory"]["joints"][0]["name"] == "tip path"
    done = server.wait_run(run["id"], WAIT_S)
    assert done["state"] == "complete", done["reason"]
    rows = list(csv.DictReader(io.StringIO(server.http.get(f"/api/runs/{run['id']}/data.csv").text)))
    assert 7.0 < float(rows[-1]["angle_deg_j0"]) < 9.0 and abs(float(rows[-1]["angle_deg_j1"])) < 1.0


def test_an_unreachable_waypoint_is_refused_naming_it_and_nothing_starts(server: Server) -> None:
    before = server.http.get("/api/runs").json()["count"]
    tip = {"waypoints_mm": [[92.0, 0.0], [60.0, 60.0]], "t_s": [0.0, 10.0]}
    for path, body in (("/api/plans", {"tip_path": tip}), ("/api/runs", {"joints": {"tip_path": tip}})):
        r = server.http.post(path, json=body)
        assert r.status_code == 422, r.text
        e = r.json()
        assert e["waypoint"] == 1 and e["t_s"] == 10.0
        assert "waypoint 1 at t = 10.0 s" in e["detail"] and "cannot reach (60.00, 60.00) mm" in e["detail"]
        assert "the nearest it gets is" in e["detail"]
    r = server.http.post(
        "/api/plans", json={"tip_path": {"waypoints_mm": [[92, 0], [91, 5], [90, 9]], "t_s": [0.0, 5.0]}}
    )
    assert r.status_code == 422 and "3 waypoints need 3 times" in r.text
    r = server.http.post("/api/plans", json={"tip_path": {"waypoints_mm": [[92, 0], [91, 5]], "t_s": [0, 0]}})
    assert r.status_code == 422 and "start at 0 s and increase" in r.text
    r = server.http.post("/api/plans", json={"tip_path": tip, "trajectory": {"joints": []}})
    assert r.status_code == 422 and "give one of" in r.text
    assert server.http.get("/api/runs").json()["count"] == before
