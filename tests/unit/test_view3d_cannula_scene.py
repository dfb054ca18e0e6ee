"""The view's cannula for given rows (backend/view3d_cannula_scene.py) in a real viser server: a
telemetry row's joint counts drawn as angles (counts / counts_per_deg), the plan's reference as
the ghost, the wires coloured by temperature, the tip and its path, read back as GET /api/view
reports them; a stored joint run's table replayed at a time; a rig without joints unchanged."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smalab.backend.instrument.listeners import Telemetry
from smalab.backend.loop.ring import row_dtype
from smalab.backend.planning.kinematics import tip_pose
from smalab.backend.replayclock import row_at
from smalab.backend.rigfile import load_rig_file
from smalab.backend.rigfile_joints import cannula_of
from smalab.backend.runtable import RunTable
from smalab.backend.view3d import WireView, temperature_colour
from smalab.backend.view3d_cannula_scene import TRAIL_POINTS, plan_reference_deg
from smalab.sim.params import RigParams, WireParams

RIG = Path(__file__).resolve().parents[2] / "rigs" / "sim-cannula.toml"
SPEC = load_rig_file(RIG)
CANNULA = cannula_of(SPEC.file)
CPD = 4096.0 / 360.0  # the rig's counts per degree (11.377778)
WAIT_S = 30.0

# A plan of joint 0 only: 0.2 s periods, the reference None (off) in its last period.
JOINT_RUN = {"plan": {"joints": [{"joint": 0, "t_s": [0.0, 0.2, 0.4], "angle_ref_deg": [0.0, 4.0, None]}]}}


def wait_for(ok: Callable[[], Any], what: str) -> Any:
    end = time.monotonic() + WAIT_S
    while time.monotonic() < end:
        got = ok()
        if got:
            return got
        time.sleep(0.02)
    raise AssertionError(f"the view did not draw {what} in {WAIT_S} s")


@pytest.fixture
def view() -> Iterator[WireView]:
    asked: list[int] = []

    def joint_run(rid: int) -> dict[str, Any] | None:
        asked.append(rid)
        return JOINT_RUN if rid == 5 else None

    v = WireView(SPEC.rig, SPEC.model_wire, port=0, cannula=CANNULA, joint_run=joint_run)
    v.asked = asked  # type: ignore[attr-defined]
    v.start()
    try:
        yield v
    finally:
        v.stop()


def rows(counts: list[list[int]], T: list[float], run_id: int, t_traj_s: float) -> np.ndarray:
    r = np.zeros(len(counts), dtype=row_dtype(4, 2))
    r["joint_counts"] = counts
    r["T_meas_C"] = T
    r["run_id"] = run_id
    r["t_traj_s"] = t_traj_s
    return r


def test_the_plans_reference_is_held_over_each_period() -> None:
    ref = [plan_reference_deg(JOINT_RUN, t, 2) for t in (0.0, 0.19, 0.2, 0.39, 0.45, 0.6, -0.1, math.nan)]
    held = [None if math.isnan(v[0]) else float(v[0]) for v in ref]
    assert held == [0.0, 0.0, 4.0, 4.0, None, None, None, None]
    assert all(math.isnan(v[1]) for v in ref)  # joint 1 is not in the plan
    assert np.isnan(plan_reference_deg(None, 1.0, 2)).all()


def test_a_telemetry_row_drawn_as_the_cannula(view: WireView) -> None:
    assert CANNULA is not None
    before = view.snapshot()["cannula"]
    assert [j["angle_deg"] for j in before["joints"]] == [None, None]  # nothing drawn yet
    assert not any(t.visible for t in view.tubes) and not any(p.visible for p in view.pins)
    T = [60.0, 24.0, 22.0, 41.0]
    # two batches: the newest row of each is drawn; the first of a run not planned for joints
    view.listener(Telemetry(rows([[0, 0], [57, 0]], T, 0, math.nan)))
    wait_for(lambda: view.snapshot()["cannula"]["joints"][0]["angle_deg"], "the first row")
    view.listener(Telemetry(rows([[0, 0], [114, -57]], T, 5, 0.25)))
    c = wait_for(lambda: (s := view.snapshot()["cannula"]) and s["run_id"] == 5 and s, "run 5's row")
    angles = [j["angle_deg"] for j in c["joints"]]
    assert angles == pytest.approx([114 / CPD, -57 / CPD], abs=1e-3)  # 10.02°, -5.01°
    assert c["joints"][0]["angle_ref_deg"] == pytest.approx(4.0, abs=1e-3)  # the plan at 0.25 s
    assert c["joints"][1]["angle_ref_deg"] is None and c["t_traj_s"] == 0.25 and c["t_s"] is None
    assert c["tip_mm"] == pytest.approx(tip_pose(CANNULA.cannula, [114 / CPD, -57 / CPD])[:2], abs=1e-3)
    # the ghost: joint 0 at its reference, joint 1 (no reference) where it is
    assert c["tip_ref_mm"] == pytest.approx(tip_pose(CANNULA.cannula, [4.0, -57 / CPD])[:2], abs=1e-3)
    assert [j["wires"] for j in c["joints"]] == [[0, 1], [2, 3]]
    assert [j["wire_T_C"] for j in c["joints"]] == [[60.0, 24.0], [22.0, 41.0]]
    assert [j["wire_colours"] for j in c["joints"]] == [
        [list(temperature_colour(t, 22.0)) for t in pair] for pair in ((60.0, 24.0), (22.0, 41.0))
    ]
    # the path: the tips drawn, the newest last
    assert c["tip_path_mm"][-1] == pytest.approx(c["tip_mm"], abs=1e-3)
    assert c["tip_path_mm"][0] == pytest.approx(tip_pose(CANNULA.cannula, [57 / CPD, 0.0])[:2], abs=1e-6)
    assert view.asked == [5]  # run 0 has no plan to ask for; run 5's asked once
    # outside the plan: no ghost
    view.listener(Telemetry(rows([[0, 0]], T, 5, 0.5)))
    c = wait_for(lambda: (s := view.snapshot()["cannula"]) and s["t_traj_s"] == 0.5 and s, "t = 0.5 s")
    assert c["joints"][0]["angle_ref_deg"] is None and c["tip_ref_mm"] is None
    assert c["tip_mm"] == pytest.approx([92.0, 0.0], abs=1e-3)
    assert view.asked == [5]


def replayed(view: WireView, ok: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    """The cannula drawn once a replay is going and ok(it) holds."""
    s = view.snapshot()
    return s["cannula"] if s["replay"] is not None and ok(s["cannula"]) else None


def _table(n: int, tick_s: float, joints: bool) -> RunTable:
    t = np.arange(n) * tick_s
    z = np.zeros((n, 4))
    angle = np.column_stack([np.linspace(0.0, 20.0, n), np.linspace(0.0, -10.0, n)])
    ref = np.column_stack([np.full(n, 15.0), np.full(n, np.nan)])
    return RunTable(
        t_s=t, t_traj_s=t - 1.0, T_ref_C=z, T_meas_C=z + 22.0 + t[:, None], T_true_C=z, width_ms=z,
        switch=z.astype(bool), strain_model=z, strain_measured=z, encoder_counts=z.astype(np.int64),
        tick_s=tick_s, joints={"angle_deg": angle, "angle_ref_deg": ref} if joints else {},
    )  # fmt: skip


def test_a_stored_joint_run_replayed_at_a_time(view: WireView) -> None:
    assert CANNULA is not None
    table = _table(5001, 0.002, joints=True)  # 10 s
    view.replay(7, lambda: table, t_s=6.0, paused=True, hold=True)
    c = wait_for(lambda: replayed(view, lambda c: c["joints"][0]["angle_deg"] is not None), "the replay")
    k = row_at(table.t_s, 6.0)
    want = table.joints["angle_deg"][k]
    assert [j["angle_deg"] for j in c["joints"]] == pytest.approx(list(want), abs=1e-3)
    assert [j["angle_ref_deg"] for j in c["joints"]] == [pytest.approx(15.0, abs=1e-3), None]
    assert c["run_id"] is None and c["t_traj_s"] == pytest.approx(table.t_traj_s[k])
    assert c["t_s"] == pytest.approx(table.t_s[k])
    assert c["joints"][0]["wire_T_C"] == pytest.approx([28.0, 28.0])
    # the path that led there: one tip per 0.2 s of run time, then the tip drawn
    path = np.array(c["tip_path_mm"])
    assert len(path) == 6.0 / 0.2 + 2
    assert path[-1] == pytest.approx(c["tip_mm"], abs=1e-3)
    assert path[1] == pytest.approx(tip_pose(CANNULA.cannula, table.joints["angle_deg"][100])[:2], abs=1e-6)
    # a seek back draws the shorter path to the earlier time
    view.replay(7, lambda: table, t_s=1.0)
    c = wait_for(lambda: (s := view.snapshot()["cannula"]) and len(s["tip_path_mm"]) < 10 and s, "the seek")
    assert len(c["tip_path_mm"]) <= 1.0 / 0.2 + 2 + 30  # it plays on from 1 s (at most a second on)


def test_a_long_replays_path_keeps_its_last_points(view: WireView) -> None:
    table = _table(100_001, 0.002, joints=True)  # 200 s
    view.replay(8, lambda: table, t_s=150.0, paused=True)
    c = wait_for(lambda: replayed(view, lambda c: len(c["tip_path_mm"]) > 2), "the path")
    assert len(c["tip_path_mm"]) == TRAIL_POINTS + 1


def test_a_replay_without_joint_angles_draws_them_unknown(view: WireView) -> None:
    table = _table(1001, 0.002, joints=False)  # a run on the joint rig not planned for its joints
    view.replay(9, lambda: table, t_s=1.0, paused=True)
    wait_for(lambda: view.snapshot()["replay"] and view.updates > 0, "the replay")
    c = view.snapshot()["cannula"]
    assert [j["angle_deg"] for j in c["joints"]] == [None, None] and c["tip_ref_mm"] is None
    assert c["tip_mm"] == pytest.approx([92.0, 0.0], abs=1e-3) and c["tip_path_mm"] == []
    assert "no angle recorded" in view.cannula.label.text  # type: ignore[union-attr]


def test_a_rig_without_joints_has_no_cannula() -> None:
    v = WireView(RigParams(), WireParams(), port=0)
    v.start()
    try:
        assert v.cannula is None and v.snapshot()["cannula"] is None
        assert all(t.visible for t in v.tubes)
    finally:
        v.stop()


def test_a_live_row_kept_before_a_replay_is_not_drawn_over_it(view: WireView) -> None:
    table = _table(1001, 0.002, joints=True)
    view.replay(10, lambda: table, t_s=1.0, paused=True, hold=True)
    wait_for(lambda: replayed(view, lambda c: c["t_s"] is not None), "the replay's frame")
    row = rows([[200, 200]], [50.0] * 4, 5, 0.25)[0]
    with view._lock:  # a row the pump kept just before the replay began, not yet drawn
        view._latest = {"T": row["T_meas_C"], "counts": row["encoder_counts"], **view.cannula.row_fields(row)}  # type: ignore[union-attr]
    time.sleep(0.5)  # 15 redraw periods
    c = view.snapshot()["cannula"]
    assert c["t_s"] == pytest.approx(table.t_s[row_at(table.t_s, 1.0)]) and c["run_id"] is None
    assert c["joints"][0]["angle_deg"] == pytest.approx(table.joints["angle_deg"][500][0], abs=1e-3)
