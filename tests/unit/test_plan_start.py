"""A joint planned from the state it starts in (backend/planning/start_state.py): a wire left hot
cools first, the clock held, below its hand-over threshold; the moves count from the measured
angle; without a start the plan is the one made for a cold joint at 0°."""

from __future__ import annotations

import numpy as np
import pytest

from smalab.backend.control.joint import SwitchRule
from smalab.backend.planning.angle_trajectory import SampledAngle, parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import PlannerOptions
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.backend.planning.start_state import JointStart, at_rest
from smalab.sim import joint_model
from smalab.sim.joint_model import JointParams

P = JointParams()
PLANT = PlantLimits()
M_F = P.wire_a.M_f_C


def down_to(angle: float, hold_s: float = 10.0) -> SampledAngle:
    spec = {
        "variable": "angle_deg",
        "joint": 0,
        "kind": "steps",
        "steps": [{"angle_deg": angle, "hold_s": hold_s}],
    }
    return sample_angle(parse_angle_json(spec)[0])


@pytest.mark.parametrize("angle", [0.0, 12.0, -20.0])
def test_a_joint_at_rest_stays_where_it_is(angle: float) -> None:
    s = joint_model.equilibrium(at_rest(P, angle), PLANT.ambient_C, PLANT.ambient_C, P)
    assert abs(s.angle_deg - angle) < 1e-9 and abs(s.sigma_a_MPa) < 1e-6 and abs(s.sigma_b_MPa) < 1e-6
    if angle == 0.0:
        assert at_rest(P, 0.0) == joint_model.assembled(P)


def test_a_cold_start_at_zero_plans_as_without_one() -> None:
    ref = down_to(-10.0)
    a = plan_joint(ref, P, PLANT)
    b = plan_joint(ref, P, PLANT, None, JointStart((PLANT.ambient_C, PLANT.ambient_C), 0.0))
    np.testing.assert_array_equal(a.T_ref_C, b.T_ref_C)
    assert a.waits == b.waits and a.execution_s == b.execution_s and a.start is None


def test_a_wire_left_hot_cools_below_its_threshold_before_its_antagonist_heats() -> None:
    ref = down_to(-10.0)  # wire b (1) bends it down
    start = JointStart((55.0, 22.0), 12.0)
    plan = plan_joint(ref, P, PLANT, None, start)
    assert plan.start == start
    first = plan.waits[0]
    assert first.start_s == 0.0 and "wire 0 cooling below" in first.reason and "left hot" in first.reason
    t_cool = PLANT.cooling_time_s(55.0, M_F)  # Eq. 8 with no input
    assert abs(first.end_s - t_cool) <= 0.2 + 1e-9  # one plan step
    heated_b = np.flatnonzero(np.isfinite(plan.T_ref_C[:, 1]))
    assert heated_b.size and plan.t_s[heated_b[0]] >= t_cool - 1e-9  # the switch rule: not before
    assert not np.isfinite(plan.T_ref_C[:, 0]).any()  # wire a is never heated: the joint goes down
    assert plan.clock_s[heated_b[0]] == 0.0  # the trajectory's clock held while it cooled
    assert abs(plan.angle_plan_deg[-1] - -10.0) < 0.1


def test_the_moves_count_from_the_measured_angle() -> None:
    """A joint left at +12° asked for +5°: the move is down (wire b), not up as from 0°."""
    ref = down_to(5.0)
    cold = plan_joint(ref, P, PLANT)
    bent = plan_joint(ref, P, PLANT, None, JointStart((22.0, 22.0), 12.0))
    assert np.isfinite(cold.T_ref_C[:, 0]).any() and not np.isfinite(cold.T_ref_C[:, 1]).any()
    assert np.isfinite(bent.T_ref_C[:, 1]).any() and not np.isfinite(bent.T_ref_C[:, 0]).any()
    assert abs(bent.angle_plan_deg[-1] - 5.0) < 0.1


def test_the_early_switch_cools_a_hot_wire_to_its_own_threshold() -> None:
    o = PlannerOptions(rule=SwitchRule(early_C=36.0))
    plan = plan_joint(down_to(-10.0), P, PLANT, o, JointStart((55.0, 22.0), 12.0))
    assert "below 36.0 °C" in plan.waits[0].reason
    assert abs(plan.waits[0].end_s - PLANT.cooling_time_s(55.0, 36.0)) <= 0.2 + 1e-9
