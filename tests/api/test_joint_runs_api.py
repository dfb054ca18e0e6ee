"""Joint runs through a real `smalab serve --rig rigs/sim-cannula.toml` (real HTTP, the loop
process, real run files): a two-joint run from upload to CSV; a reversal that waits for the
cooling (the antagonist's switch stays open until the active wire reads below M_f, read from
the run's table); a bad joint trajectory refused with its reason and nothing started; angle
trajectories refused in words on a rig without joints (docs/joints.md, issue 11 §5)."""

from __future__ import annotations

import csv
import io
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest

from smalab import load_run
from tests.server import Server, messages, telemetry

WAIT_S = 600.0  # a busy 2-core machine: the sim clock slows rather than the test failing
RIG = Path(__file__).resolve().parents[2] / "rigs" / "sim-cannula.toml"
M_F_C = 28.0  # the rig's wires' M_f (its [wire] defaults)

# Joint 0 bends to 10° in 20 s; joint 1 waits, then bends to -5° (they take turns climbing:
# at 2 A two wires climbing at once do not fit one 200 ms period).
TWO_JOINTS = {
    "joints": [
        {"kind": "table", "variable": "angle_deg", "joint": 0, "name": "two joints",
         "t_s": [0, 20, 70], "values": [0, 10, 10], "sample_s": 1},
        {"kind": "table", "variable": "angle_deg", "joint": 1, "t_s": [0, 40, 70], "values": [0, 0, -5],
         "sample_s": 1},
    ]
}  # fmt: skip
# 15° then -5° after 15 s: sooner than wire 0 can cool below M_f (refused; its stretched version runs).
REVERSAL = {"kind": "steps", "variable": "angle_deg", "joint": 0,
            "steps": [{"angle_deg": 15, "hold_s": 15}, {"angle_deg": -5, "hold_s": 15}]}  # fmt: skip


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("joints"), speed=20.0, args=("--rig", str(RIG))) as srv:
        yield srv


def _table(server: Server, rid: int) -> list[dict[str, str]]:
    r = server.http.get(f"/api/runs/{rid}/data.csv")
    assert r.status_code == 200, r.text
    return list(csv.DictReader(io.StringIO(r.text)))


def _col(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] not in ("", "nan") else np.nan for r in rows])


def test_the_rig_names_its_joints_and_previews_an_angle_trajectory(server: Server) -> None:
    rig = server.http.get("/api/rig").json()
    assert [(j["name"], j["wires"], j["segment_mm"]) for j in rig["joints"]] == [
        ("proximal", [0, 1], 30.0),
        ("distal", [2, 3], 20.0),
    ]
    r = server.http.post("/api/trajectories/preview", json=REVERSAL)
    assert r.status_code == 200, r.text
    assert r.json()["joints"][0]["angle_deg"] == [15.0, -5.0, -5.0]
    assert server.http.get("/api/trajectories").json()["count"] == 0  # a preview stores nothing


def test_a_two_joint_run_from_upload_to_csv(server: Server) -> None:
    up = server.upload(TWO_JOINTS)
    assert up["kind"] == "angle_joints" and [j["joint"] for j in up["joints"]] == [0, 1]
    assert server.http.get(f"/api/trajectories/{up['id']}").json()["joints"][1]["angle_deg"][-1] < -4.5
    plan = server.http.post("/api/plans", json={"trajectory_id": up["id"]})
    assert plan.status_code == 200, plan.text
    p = plan.json()
    assert [j["min_switches"] for j in p["joints"]] == [0, 0]
    assert [j["wires"] for j in p["joints"]] == [[0, 1], [2, 3]]
    assert (
        p["execution_s"] > 70.0
        and p["joints"][0]["waits"][0]["reason"].startswith("wire 0 preheating")
        and p["joints"][0]["waits"][0]["wires"] == [0]
    )
    with telemetry(server) as ws:
        r = server.http.post(
            "/api/runs", json={"joints": {"trajectory_id": up["id"]}, "controller": "model", "seed": 2}
        )
        assert r.status_code == 201, r.text
        run = r.json()
        batches = [m for m in messages(ws, 3.0) if m["type"] == "telemetry" and run["id"] in m["run_id"]]
    assert batches, "no telemetry of the run"
    last = batches[-1]
    assert len(last["joint_angle_deg"]) == 2 and len(last["joint_angle_deg"][0]) == len(last["tick"])
    assert any(v is not None for m in batches for v in m["joint_angle_ref_deg"][0])
    assert len(last["moment_Nmm"]) == 2 and "T_meas_C" in last  # the wires' fields as before

    assert (
        run["joint_run"]["pairs"] == [[0, 1], [2, 3]]
        and run["joint_run"]["thresholds_C"] == [[M_F_C] * 2] * 2
    )
    assert [w["kind"] for w in run["wires"]] == ["joint_plan"] * 4
    done = server.wait_run(run["id"], WAIT_S)
    assert done["state"] == "complete", done["reason"]

    rows = _table(server, run["id"])
    assert {"angle_deg_j0", "angle_ref_deg_j1", "moment_Nmm_j0", "moment_u_Nmm_j1", "joint_counts_j0"} <= set(
        rows[0]
    )
    angle0, angle1 = _col(rows, "angle_deg_j0"), _col(rows, "angle_deg_j1")
    assert 9.0 < angle0[-1] < 11.0 and -6.0 < angle1[-1] < -4.0  # where the trajectory ends
    sw = np.column_stack([_col(rows, f"switch{s}") for s in ("", "_1", "_2", "_3")]).astype(bool)
    assert not (sw[:, 0] & sw[:, 1]).any() and not (sw[:, 2] & sw[:, 3]).any()  # never both of a pair
    assert not sw[:, 1].any() and not sw[:, 2].any()  # the wires that bend the other way stayed off
    assert np.isfinite(_col(rows, "moment_Nmm_j0")[-1]) and _col(rows, "moment_u_Nmm_j0")[-1] > 0.0

    figs = [done["metrics"][w]["joint"] for w in (0, 2)]
    assert [f["name"] for f in figs] == ["proximal", "distal"]
    for f in figs:
        assert f["switches_used"] == f["switches_planned"] == 0
        assert f["rms_angle_error_deg"] < 2.0 and f["energy_J"] > 1.0 and not f["both_wires_on"]
        assert f["warnings"] == []  # it followed
    with h5py.File(io.BytesIO(server.http.get(f"/api/runs/{run['id']}/data.h5").content)) as f:
        assert f["joint_counts"].shape[1] == 2 and f["angle_deg"].shape[1] == 2
        assert json.loads(f.attrs["joint_run"])["names"] == ["proximal", "distal"]
        assert f["angle_deg"].attrs["units"] == "degree"
    ds = load_run(f"{server.url}/api/runs/{run['id']}")
    assert ds["angle_deg"].dims == ("time", "joint") and ds.sizes["joint"] == 2
    assert ds["moment_Nmm"].attrs["units"] == "N mm" and ds["joint_counts"].shape[1] == 2
    assert float(ds["angle_deg"][-1, 0]) == pytest.approx(angle0[-1], abs=1e-3)
    assert server.http.get(f"/api/runs/{run['id']}/data.nc").status_code == 200


def test_a_reversal_mid_run_waits_for_the_cooling(server: Server) -> None:
    refused = server.http.post("/api/plans", json={"trajectory": REVERSAL})
    assert refused.status_code == 422
    body = refused.json()
    assert "reverses sooner than the cooling allows" in body["detail"] and body["t_s"] == 15.0
    nearest = body["nearest"]["joints"][0]
    assert nearest["min_switches"] == 1 and nearest["execution_s"] > 60.0
    r = server.http.post("/api/runs", json={"joints": {"trajectory": REVERSAL, "stretch": True},
                                            "controller": "model", "seed": 3})  # fmt: skip
    assert r.status_code == 201, r.text
    done = server.wait_run(r.json()["id"], WAIT_S)
    assert done["state"] == "complete", done["reason"]
    rows = _table(server, done["id"])
    T0, sw0, sw1 = (
        _col(rows, "T_meas_C"),
        _col(rows, "switch").astype(bool),
        _col(rows, "switch_1").astype(bool),
    )
    assert sw0.any() and sw1.any()
    last_a, first_b = int(np.flatnonzero(sw0)[-1]), int(np.flatnonzero(sw1)[0])
    assert first_b > last_a  # wire 1 only once wire 0 is done
    assert T0[first_b] < M_F_C  # ... and has cooled below its M_f (the loop's guard)
    assert T0[last_a] > 35.0  # it was hot: the wait was real
    fig = done["metrics"][0]["joint"]
    assert fig["switches_used"] == fig["switches_planned"] == 1
    angle = _col(rows, "angle_deg_j0")
    assert angle.max() > 12.0 and angle[-1] < -3.0
    # the model controller's integral is off in a joint run unless asked for (docs/joints.md): with
    # the instrument's ki 0.25/s the wire settled hot and the joint 3.4° past -5° (3.3° RMS where
    # the plan is at the reference, seed 3), without it 0.31°
    assert done["gains"]["model"]["ki_per_s"] == 0.0
    assert server.http.get("/api/gains").json()["model"]["ki_per_s"] > 0.0
    assert fig["rms_angle_error_tracking_deg"] < 1.0 and fig["warnings"] == []
    with_integral = {"model": {"ki_per_s": 0.25}}
    asked = server.http.post("/api/runs", json={"joints": {"trajectory": REVERSAL, "stretch": True},
                                                "controller": "model", "gains": with_integral})  # fmt: skip
    assert asked.status_code == 201, asked.text
    assert asked.json()["gains"]["model"]["ki_per_s"] == 0.25
    assert server.http.post(f"/api/runs/{asked.json()['id']}/stop").status_code == 200
    server.wait_run(asked.json()["id"], WAIT_S)


def test_a_bad_joint_trajectory_is_refused_and_nothing_starts(server: Server) -> None:
    before = server.http.get("/api/runs").json()["count"]
    bad = {"kind": "steps", "variable": "angle_deg", "joint": 0, "steps": [{"angle_deg": 50, "hold_s": 20}]}
    r = server.http.post("/api/runs", json={"joints": {"trajectory": bad}})
    assert r.status_code == 422
    assert "outside its reach" in r.json()["detail"] and r.json()["t_s"] == 0.0
    assert r.json()["nearest"] is not None  # the angles clipped
    r = server.http.post("/api/runs", json={"joints": {"trajectory": {**bad, "joint": 3}}})
    assert r.status_code == 422 and "this rig has joints 0 to 1" in r.json()["detail"]
    r = server.http.post("/api/runs", json={"joints": {"trajectory": REVERSAL}})  # not stretched
    assert r.status_code == 422 and "cooling" in r.json()["detail"]
    both = server.upload({"kind": "steps", "steps": [{"T_C": 30, "hold_s": 5}]})
    r = server.http.post("/api/runs", json={"trajectory_id": both["id"]})  # every wire: both of each pair
    assert r.status_code == 422 and "antagonistic pair" in r.json()["detail"]
    assert server.http.get("/api/runs").json()["count"] == before


def test_angle_trajectories_are_refused_on_a_rig_without_joints(tmp_path: Path) -> None:
    with Server(tmp_path, speed=20.0) as srv:
        r = srv.http.post("/api/trajectories", json=REVERSAL)
        assert r.status_code == 422 and "this rig has no joints" in r.json()["detail"]
        r = srv.http.post("/api/plans", json={"trajectory": REVERSAL})
        assert r.status_code == 422 and "[[joint]]" in r.json()["detail"]
        assert srv.http.get("/api/runs").json()["count"] == 0


def test_one_plan_at_a_time(server: Server) -> None:
    """A long plan holds the planner; another asked meanwhile is a 503 in words, then plans again."""
    long = {"kind": "steps", "variable": "angle_deg", "joint": 0,
            "steps": [{"angle_deg": 10 if k % 2 else -10, "hold_s": 60} for k in range(30)]}  # fmt: skip
    first: list[int] = []

    def long_plan() -> None:  # until it gets the planner (a short plan of the loop below may hold it)
        while not first or first[-1] in (429, 503):
            first.append(server.http.post("/api/plans", json={"trajectory": long}, timeout=300).status_code)
            time.sleep(0.3)

    t = threading.Thread(target=long_plan)
    t.start()
    busy = None
    while t.is_alive() and busy is None:
        r = server.http.post("/api/plans", json={"trajectory": REVERSAL})
        if r.status_code == 503:
            busy = r.json()["detail"]
        time.sleep(0.3)  # under the previews' rate limit
    t.join(300)
    assert busy is not None and "another plan is being computed" in busy, "the long plan ended first"
    assert first and first[-1] in (200, 422)
    assert server.http.post("/api/plans", json={"trajectory": REVERSAL}).status_code == 422  # planned again


def test_two_joints_moving_together_plan_and_a_demand_that_does_not_fit_gets_a_nearest(
    server: Server,
) -> None:
    # the reviewer's: both joints move from t = 0 (their start-up preheats share the period)
    together = {
        "joints": [
            {"kind": "table", "variable": "angle_deg", "joint": k, "t_s": [0, t, 60], "values": [0, a, a]}
            for k, t, a in ((0, 30, 15.0), (1, 20, -10.0))
        ]
    }
    r = server.http.post("/api/plans", json={"trajectory": together}, timeout=300)
    assert r.status_code == 200, r.text
    assert [j["warnings"] for j in r.json()["joints"]] == [[], []]
    steps = {
        "joints": [
            {"kind": "steps", "variable": "angle_deg", "joint": k, "steps": [{"angle_deg": a, "hold_s": 60}]}
            for k, a in ((0, 30.0), (1, -30.0))
        ]
    }
    r = server.http.post("/api/plans", json={"trajectory": steps}, timeout=300)
    assert r.status_code == 422, r.text
    body = r.json()
    assert "would fit them" in body["detail"] and body["detail"].endswith("s in all)")
    assert body["nearest"] is not None and len(body["nearest"]["joints"]) == 2
    r = server.http.post("/api/plans", json={"trajectory": steps, "stretch": True}, timeout=300)
    assert r.status_code == 200, r.text
    assert r.json()["execution_s"] == pytest.approx(body["nearest"]["execution_s"])


def test_a_paper_controller_joint_run_that_does_not_follow_says_so(server: Server) -> None:
    # the paper's Eq. 9 widths are too short on this rig to move the joint (docs/joints.md)
    ramp = {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 20, 40], "values": [0, 10, 10]}
    r = server.http.post("/api/runs", json={"joints": {"trajectory": ramp}, "controller": "paper"})
    assert r.status_code == 201, r.text
    done = server.wait_run(r.json()["id"], WAIT_S)
    assert done["state"] == "complete", done["reason"]
    fig = done["metrics"][0]["joint"]
    assert fig["rms_angle_error_deg"] > 2.0
    assert any("over 2°" in w for w in fig["warnings"]), fig
