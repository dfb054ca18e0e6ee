"""The 3D view's cannula through a real `smalab serve --rig rigs/sim-cannula.toml` (issue 11 §6:
"the 3D view's cannula pose read back through /api/view matches the measured angles"): during a
short joint run, every pose GET /api/view reports equals the run's CSV at the row it drew
(within one encoder count), its tip is the kinematics' tip for those angles and its reference
the plan's; a replay seeked to a time draws the CSV's angles at that time, and a seek moves it."""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smalab.backend.planning.kinematics import Cannula, tip_pose
from tests.server import Server

WAIT_S = 600.0  # a busy 2-core machine: the sim clock slows rather than the test failing
RIG = Path(__file__).resolve().parents[2] / "rigs" / "sim-cannula.toml"
COUNT_DEG = 360.0 / 4096.0  # one encoder count of the rig's joints, deg
CANNULA = Cannula(segments_mm=(30.0, 20.0), bend_mm=(21.0, 21.0), ranges_deg=((-35.0, 35.0),) * 2)
# Joint 0 bends to 8° in 12 s and holds; joint 1 stays straight.
BEND = {"kind": "table", "variable": "angle_deg", "joint": 0, "name": "bend for the view",
        "t_s": [0, 12, 20], "values": [0, 8, 8], "sample_s": 1}  # fmt: skip


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("viewcannula"), speed=10.0, args=("--rig", str(RIG))) as srv:
        yield srv


def csv_columns(server: Server, rid: int) -> dict[str, np.ndarray]:
    r = server.http.get(f"/api/runs/{rid}/data.csv")
    assert r.status_code == 200, r.text
    rows = list(csv.DictReader(io.StringIO(r.text)))
    return {k: np.array([float(x[k]) if x[k] not in ("", "nan") else np.nan for x in rows]) for k in rows[0]}


def shows(v: dict[str, Any], t: float) -> bool:
    """The view replays at run time t (s) and has drawn the joints' angles there."""
    replay = v["replay"]
    drawn = v["cannula"]["t_s"]  # the run time of the row the cannula shows (null: live)
    return bool(replay and abs(replay["t_s"] - t) < 0.01 and drawn is not None and abs(drawn - t) < 0.01)


def angles(c: dict[str, Any]) -> list[float]:
    return [j["angle_deg"] for j in c["joints"]]


def test_the_cannula_drawn_live_and_replayed_matches_the_measured_angles(server: Server) -> None:
    # The view draws the wires from the telemetry: until its first row (a moment after the
    # server is healthy) it reports none, "waiting for telemetry".
    v = server.view_when(lambda v: len(v["wires"]) > 0)
    assert [(j["name"], j["wires"]) for j in v["cannula"]["joints"]] == [
        ("proximal", [0, 1]),
        ("distal", [2, 3]),
    ]
    assert len(v["wires"]) == 4  # the wires' fields as before

    traj = server.upload({"joints": [BEND]})
    r = server.http.post("/api/runs", json={"joints": {"trajectory_id": traj["id"]}, "controller": "model"})
    assert r.status_code == 201, r.text
    rid = r.json()["id"]
    live: list[dict[str, Any]] = []  # every pose of the run the view reported while it ran
    end = time.monotonic() + WAIT_S
    while time.monotonic() < end:
        v = server.http.get("/api/view").json()
        c = v["cannula"]
        if c["run_id"] == rid and c["t_traj_s"] is not None and c["t_traj_s"] >= 0.0:
            live.append(c)  # (while it preheats, every row's clock reads -1 s: not one row)
        if server.http.get(f"/api/runs/{rid}").json()["state"] not in ("queued", "running"):
            break
        time.sleep(0.05)
    done = server.http.get(f"/api/runs/{rid}").json()
    assert done["state"] == "complete", done["reason"]
    col = csv_columns(server, rid)
    assert np.nanmax(col["angle_deg_j0"]) > 7.0  # the joint bent

    bent = [c for c in live if c["joints"][0]["angle_deg"] > 2.0]
    assert len(live) >= 5 and bent, f"{len(live)} live poses, {len(bent)} bent"
    for c in live:
        k = int(np.argmin(np.abs(col["t_traj_s"] - c["t_traj_s"])))  # the row it drew
        assert abs(col["t_traj_s"][k] - c["t_traj_s"]) < 1.5e-3
        near = slice(max(k - 1, 0), k + 2)  # the CSV's clock, to its 1 ms print
        for j in (0, 1):
            assert np.min(np.abs(col[f"angle_deg_j{j}"][near] - c["joints"][j]["angle_deg"])) <= COUNT_DEG
        ref = col["angle_ref_deg_j0"][k]
        if np.isfinite(ref) and c["joints"][0]["angle_ref_deg"] is not None:
            assert c["joints"][0]["angle_ref_deg"] == pytest.approx(ref, abs=1e-3)
        assert c["joints"][1]["angle_ref_deg"] is None  # joint 1 is not in the trajectory
        assert c["tip_mm"] == pytest.approx(tip_pose(CANNULA, angles(c))[:2], abs=1e-3)
        assert c["joints"][0]["wire_T_C"][0] == pytest.approx(col["T_meas_C"][k], abs=0.05)
    assert any(c["joints"][0]["angle_ref_deg"] is not None for c in live)  # the ghost was drawn
    assert len(live[-1]["tip_path_mm"]) >= 2

    # A replay seeked to a time draws the CSV's angles at that time (the last row at or before it).
    t_mid = float(col["t_s"][int(np.argmax(col["angle_deg_j0"] >= 4.0))]) + 0.05  # half way up
    drawn = []
    for t in (t_mid, float(col["t_s"][-1]) - 1.0):
        r = server.http.post(f"/api/runs/{rid}/replay", json={"t_s": t, "paused": True, "hold": True})
        assert r.status_code == 202, r.text
        v = server.view_when(lambda v, t=t: shows(v, t))
        c = v["cannula"]
        assert v["replaying"] == rid and c["run_id"] is None and c["t_s"] == v["replay"]["t_s"]
        k = int(np.searchsorted(col["t_s"], v["replay"]["t_s"] + 5e-4, side="right")) - 1
        for j in (0, 1):
            assert c["joints"][j]["angle_deg"] == pytest.approx(col[f"angle_deg_j{j}"][k], abs=COUNT_DEG)
        ref = col["angle_ref_deg_j0"][k]
        assert c["joints"][0]["angle_ref_deg"] == (pytest.approx(ref, abs=1e-3) if np.isfinite(ref) else None)
        assert c["t_traj_s"] == pytest.approx(col["t_traj_s"][k], abs=1.5e-3)
        assert c["tip_mm"] == pytest.approx(tip_pose(CANNULA, angles(c))[:2], abs=1e-3)
        assert len(c["tip_path_mm"]) >= 2 and c["tip_path_mm"][-1] == pytest.approx(c["tip_mm"], abs=1e-3)
        drawn.append(c["joints"][0]["angle_deg"])
    assert 3.5 < drawn[0] < 6.0 and drawn[1] > 7.0  # the seek moved what is drawn
    assert server.http.delete("/api/view/replay").json()["replaying"] is None
