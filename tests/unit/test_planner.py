"""The joint planner (backend/planning/): switches, cooling waits, refusals in words."""

from __future__ import annotations

import numpy as np
import pytest

from smalab.backend.control.joint import SwitchRule
from smalab.backend.planning.angle_trajectory import parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import PlannerOptions, PlanRefused
from smalab.backend.planning.period_fit import check_period, plan_joints
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.backend.trajectories import TrajectoryError
from smalab.sim.joint_model import JointParams

P = JointParams()
PLANT = PlantLimits()


def steps(*pairs: tuple[float, float], joint: int = 0) -> dict[str, object]:
    return {
        "kind": "steps",
        "variable": "angle_deg",
        "joint": joint,
        "steps": [{"angle_deg": a, "hold_s": h} for a, h in pairs],
    }


def plan(data: dict[str, object], **opts: object):  # type: ignore[no-untyped-def]
    return plan_joint(sample_angle(parse_angle_json(data)[0]), P, PLANT, PlannerOptions(**opts))  # type: ignore[arg-type]


def test_parse_refuses_in_words() -> None:
    with pytest.raises(TrajectoryError, match="variable"):
        parse_angle_json(
            {"kind": "steps", "variable": "temperature", "steps": [{"angle_deg": 1, "hold_s": 1}]}
        )
    with pytest.raises(TrajectoryError, match="each joint once"):
        parse_angle_json({"joints": [steps((5.0, 10.0)), steps((6.0, 10.0))]})
    assert [
        t.joint for t in parse_angle_json({"joints": [steps((5.0, 10.0)), steps((6.0, 10.0), joint=1)]})
    ] == [0, 1]


def test_known_trajectory_has_its_known_switch_count() -> None:
    # up, further up, down, up again: two reversals, so two switches
    p = plan(steps((20.0, 60.0), (30.0, 60.0), (-15.0, 90.0), (10.0, 90.0)))
    assert p.min_switches == 2
    assert [s.to_wire for s in p.switches] == [1, 0]
    assert p.stretched_s == 0.0 and p.warnings == ()
    assert p.execution_s == pytest.approx(300.0, abs=15.0)  # the trajectory plus the start-up preheat


def test_a_monotone_trajectory_needs_no_switch() -> None:
    p = plan(
        {
            "kind": "polynomial",
            "variable": "angle_deg",
            "coefficients": [0.0, 0.5],
            "duration_s": 60,
            "sample_s": 0.2,
        }
    )
    assert p.min_switches == 0 and p.switches == ()
    moving = p.t_s > p.waits[0].end_s + 5.0  # the wire climbs the last 3 °C of its preheat first
    assert np.max(np.abs(p.angle_plan_deg[moving] - p.angle_ref_deg[moving])) < 0.1
    assert np.all(np.isnan(p.T_ref_C[:, 1]))  # wire b is never heated


def test_a_reversal_is_never_planned_before_the_cooling_allows_it() -> None:
    p = plan(steps((20.0, 60.0), (30.0, 60.0), (-15.0, 90.0), (10.0, 90.0)))
    for sw in p.switches:
        k = int(np.searchsorted(p.t_s, sw.t_s - 1e-9))
        old = 1 - sw.to_wire
        # the antagonist is off until then; the hot wire has cooled below M_f (passive cooling of the plan)
        assert np.all(np.isnan(p.T_ref_C[:k, sw.to_wire][p.t_s[:k] > sw.t_s - 30.0]))
        cooling = [w for w in p.waits if w.end_s == pytest.approx(sw.t_s)][0]
        T_hot = np.nan_to_num(p.T_ref_C[:, old], nan=-1.0)[p.t_s < cooling.start_s].max()
        needed = PLANT.cooling_time_s(float(T_hot), P.wire_a.M_f_C)
        assert sw.t_s - cooling.start_s >= needed - 0.2 - 1e-9


def test_a_reversal_too_soon_is_refused_with_time_reason_and_a_stretched_version() -> None:
    with pytest.raises(PlanRefused) as info:
        plan(steps((30.0, 20.0), (-10.0, 60.0)))
    e = info.value
    assert e.t_s == pytest.approx(20.0)
    assert "at t = 20.0 s" in str(e) and "cool below 28.0 °C" in str(e)
    assert e.nearest is not None and e.nearest.stretched_s > 10.0
    assert e.nearest.execution_s > 80.0 + e.nearest.stretched_s - 1.0
    assert len(e.nearest.switches) == 1  # still the minimum


def test_early_switch_waits_less_and_needs_a_hotter_antagonist() -> None:
    traj = steps((30.0, 120.0), (-20.0, 120.0))
    paper = plan(traj, stretch=True)
    early = plan(traj, stretch=True, rule=SwitchRule(early_C=36.0))
    wait = [w.end_s - w.start_s for w in paper.waits if "cooling" in w.reason][0]
    wait_early = [w.end_s - w.start_s for w in early.waits if "cooling" in w.reason][0]
    assert wait_early < wait - 5.0
    assert early.peak_C[1] > paper.peak_C[1]  # the stiffer, still-austenitic antagonist costs heat


def test_an_angle_out_of_reach_is_refused_with_the_clipped_version() -> None:
    with pytest.raises(
        PlanRefused, match=r"at t = 10.0 s joint 0's angle 45.0° is outside its reach"
    ) as info:
        plan(steps((10.0, 10.0), (45.0, 30.0)))
    assert info.value.nearest is not None
    assert info.value.nearest.angle_ref_deg.max() < 38.0


def test_joints_that_do_not_fit_one_period_are_refused() -> None:
    hot = plan(steps((35.0, 60.0)))
    check_period([hot], PLANT, 200.0)  # one joint fits
    with pytest.raises(PlanRefused, match=r"of the 200 ms period .*joint 0 wire 0.*supply of"):
        check_period([hot, hot, hot], PLANT, 200.0)


def test_a_reversal_in_a_room_warmer_than_m_f_is_refused() -> None:
    warm = PlantLimits(ambient_C=30.0)
    ref = sample_angle(parse_angle_json(steps((20.0, 60.0), (-10.0, 60.0)))[0])
    with pytest.raises(
        PlanRefused, match=r"at t = 60.0 s .* 30.0 °C room a wire never cools below .* 28.0 °C"
    ):
        plan_joint(ref, P, warm, PlannerOptions(stretch=True))
    ok = plan_joint(ref, P, warm, PlannerOptions(stretch=True, rule=SwitchRule(early_C=34.0)))
    assert len(ok.switches) == 1


def test_two_joints_planned_together_and_a_missing_joint_refused() -> None:
    # joint 1 starts moving 30 s later: climbing together at 1.6 °C/s would not fit one period
    data = {"joints": [steps((10.0, 60.0)), steps((0.0, 30.0), (-8.0, 30.0), (5.0, 60.0), joint=1)]}
    # at 2 A one wire climbing at 1.6 °C/s takes ~150 ms of the 200: a 2.5 A supply leaves room
    supply = PlantLimits(current_A=2.5)
    plans = plan_joints(parse_angle_json(data), [P, P], supply, 200.0, PlannerOptions(stretch=True))
    assert [p.joint for p in plans] == [0, 1]
    assert [len(p.switches) for p in plans] == [0, 1]
    with pytest.raises(PlanRefused, match="the rig has joints 0 to 0"):
        plan_joints(parse_angle_json(data), [P], supply, 200.0)


def test_polynomial_and_table_are_sampled_as_todays_trajectories() -> None:
    poly = sample_angle(
        parse_angle_json(
            {
                "kind": "polynomial",
                "variable": "angle_deg",
                "coefficients": [1.0, 0.5],
                "duration_s": 10,
                "sample_s": 2,
            }
        )[0]
    )
    assert poly.t_s.tolist() == [0.0, 2.0, 4.0, 6.0, 8.0]
    assert poly.angle_deg.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert poly.at(3.9) == 2.0  # zero-order hold
    table = sample_angle(
        parse_angle_json(
            {"kind": "table", "variable": "angle_deg", "t_s": [0, 10], "values": [0, 20], "sample_s": 5}
        )[0]
    )
    assert table.angle_deg.tolist() == [0.0, 10.0] and table.duration_s == 10.0


def test_widths_that_fit_only_without_the_tick_rounding_get_a_longer_period() -> None:
    data = {"joints": [steps((15.0, 60.0)), steps((0.0, 30.0), (-10.0, 30.0), (5.0, 60.0), joint=1)]}
    refs = [sample_angle(t) for t in parse_angle_json(data)]
    as_planned = [plan_joint(r, P, PLANT, PlannerOptions(stretch=True)) for r in refs]
    with pytest.raises(
        PlanRefused, match=r"at t = 32.0 s .*199 ms of the 200 ms period.*a period of 206 ms fits"
    ):
        check_period(as_planned, PLANT, 200.0)
    # plan_joints lets the joints share the period instead (a slower climb): the same trajectories plan
    shared = plan_joints(parse_angle_json(data), [P, P], PLANT, 200.0, PlannerOptions(stretch=True))
    check_period(shared, PLANT, 200.0)
