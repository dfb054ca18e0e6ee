"""Joints that heat together share the PWM period (issue 11 §3/§4, docs/joints.md): the planner's
own start-up preheats are laid so they fit; a trajectory whose own demand does not fit is refused
in a whole sentence with the nearest version (slowed), which itself plans."""

from __future__ import annotations

from pathlib import Path

import pytest

from smalab.backend.planning.angle_trajectory import parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import PlannerOptions, PlanRefused
from smalab.backend.planning.period_fit import check_period, plan_joints
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.backend.rigfile import load_rig_file
from smalab.backend.rigfile_joints import CannulaRig, cannula_of
from smalab.sim.joint_model import JointParams

RIG = Path(__file__).resolve().parents[2] / "rigs" / "sim-cannula.toml"


def cannula() -> CannulaRig:
    c = cannula_of(load_rig_file(RIG).file)
    assert c is not None
    return c


def table(joint: int, t_s: list[float], values: list[float]) -> dict[str, object]:
    return {"kind": "table", "variable": "angle_deg", "joint": joint, "t_s": t_s, "values": values}


@pytest.mark.parametrize(
    "data",
    [
        # the reviewer's: both joints moving together from t = 0
        {"joints": [table(0, [0, 30, 60], [0, 15, 15]), table(1, [0, 20, 60], [0, -10, -10])]},
        {"joints": [table(0, [0, 60], [0, 5]), table(1, [0, 60], [0, 5])]},
    ],
)
def test_two_joints_moving_together_plan(data: dict[str, object]) -> None:
    c = cannula()
    trajs = parse_angle_json(data)
    # as each joint alone plans them, both start-up preheats climb at once and overflow the period
    alone = [plan_joint(sample_angle(t), c.joints[t.joint], c.plant) for t in trajs]
    with pytest.raises(PlanRefused, match="of the 200 ms period"):
        check_period(alone, c.plant, c.period_ms)
    plans = plan_joints(trajs, list(c.joints), c.plant, c.period_ms)
    check_period(plans, c.plant, c.period_ms)
    assert [p.joint for p in plans] == [0, 1]
    for p in plans:
        assert p.warnings == ()  # they still follow their references
        assert abs(p.angle_plan_deg[-1] - p.angle_ref_deg[-1]) < 0.5


def test_a_demand_that_does_not_fit_is_refused_whole_with_a_nearest_that_plans() -> None:
    c = cannula()
    data = {
        "joints": [
            {"kind": "steps", "variable": "angle_deg", "joint": k, "steps": [{"angle_deg": a, "hold_s": 60}]}
            for k, a in ((0, 30.0), (1, -30.0))
        ]
    }
    with pytest.raises(PlanRefused) as info:
        plan_joints(parse_angle_json(data), list(c.joints), c.plant, c.period_ms)
    msg = str(info.value)
    assert "of the 200 ms period" in msg and "would fit them" in msg
    assert "nearest: the same trajectories" in msg and msg.endswith("s in all)")
    nearest = info.value.nearest_plans
    assert nearest is not None and len(nearest) == 2
    check_period(list(nearest), c.plant, c.period_ms)
    accepted = plan_joints(
        parse_angle_json(data), list(c.joints), c.plant, c.period_ms, PlannerOptions(stretch=True)
    )
    assert [p.execution_s for p in accepted] == pytest.approx([p.execution_s for p in nearest])
    assert all(any("times slower" in w for w in p.warnings) for p in accepted)


def test_a_ramp_warns_only_where_the_wire_misses_a_sample_and_says_by_how_much() -> None:
    def ramp(deg: float, t: float) -> tuple[str, ...]:
        ref = sample_angle(parse_angle_json(table(0, [0, t, t + 20], [0, deg, deg]))[0])
        return plan_joint(ref, JointParams(), PlantLimits()).warnings

    assert ramp(8.0, 20.0) == ()  # the zero-order hold's 0.8° jumps are caught before the next sample
    (warning,) = ramp(20.0, 5.0)
    assert "1.6 °C/s: up to" in warning and "° behind when the next sample comes" in warning
    assert float(warning.split("up to ")[1].split("°")[0]) > 0.5
