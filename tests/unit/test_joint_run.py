"""The headless joint check (backend/planning/joint_run.py): planner -> rule -> controllers -> plant."""

from __future__ import annotations

import numpy as np
import pytest

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.planning.angle_trajectory import parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import PlannerOptions
from smalab.backend.planning.joint_run import JointRunOptions, run_joint
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.sim.joint_plant import JointRig

JR = JointRig()


def _plan(data: dict[str, object]):  # type: ignore[no-untyped-def]
    return plan_joint(
        sample_angle(parse_angle_json(data)[0]), JR.joint, PlantLimits(), PlannerOptions(stretch=True)
    )


def test_smooth_trajectory_is_tracked_within_half_a_degree() -> None:
    plan = _plan(
        {
            "kind": "polynomial",
            "variable": "angle_deg",
            "coefficients": [0.0, 0.5],
            "duration_s": 60,
            "sample_s": 0.2,
        }
    )
    r = run_joint(plan, JR, PlantKnowledge(), JointRunOptions(seed=1))
    assert r.rms_deg() <= 0.5  # the target
    assert r.switches_used == 0 == r.min_switches
    assert max(r.peak_C) < 90.0 and not r.tripped
    assert r.energy_J[0] > 0.0 and r.energy_J[1] == 0.0


def test_reversals_use_the_minimum_switches_and_never_heat_against_a_hot_wire() -> None:
    plan = _plan(
        {
            "kind": "steps",
            "variable": "angle_deg",
            "steps": [{"angle_deg": 25, "hold_s": 60}, {"angle_deg": -15, "hold_s": 90}],
        }
    )
    r = run_joint(plan, JR, PlantKnowledge(), JointRunOptions(seed=2))
    assert r.switches_used == r.min_switches == 1
    assert not np.any((r.width_ms[:, 0] > 0) & (r.width_ms[:, 1] > 0))  # one wire per period
    first_b = int(np.flatnonzero(r.width_ms[:, 1] > 0)[0])
    # the reading of wire a (at the start of that period) was below its M_f when b was first heated
    assert r.T_meas_C[first_b - 1, 0] < JR.joint.wire_a.M_f_C
    assert r.angle_meas_deg[-1] == pytest.approx(-15.0, abs=1.0)
    assert abs(float(np.mean(r.moment_Nmm[-50:]))) < 0.1  # no external moment, none sensed


def test_an_external_moment_is_sensed_during_a_run() -> None:
    plan = _plan({"kind": "steps", "variable": "angle_deg", "steps": [{"angle_deg": 20, "hold_s": 60}]})
    r = run_joint(plan, JR, PlantKnowledge(), JointRunOptions(seed=0, moment_Nmm=-0.5))
    late = slice(-50, None)
    assert float(np.mean(r.moment_Nmm[late])) == pytest.approx(-0.5, abs=0.1)
    assert float(np.mean(r.moment_u_Nmm[late])) > 0.0


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"kind": "steps", "variable": "angle_deg", "steps": [{"angle_deg": True, "hold_s": 5}]}, "angle"),
        ({"kind": "steps", "variable": "angle_deg", "steps": [{"angle_deg": 1, "hold_s": "5"}]}, "hold_s"),
        ({"joints": [{"kind": "table", "variable": "angle_deg", "t_s": [0, True], "values": [0, 5]}]}, "t_s"),
    ],
)
def test_an_angle_trajectorys_numbers_are_numbers(spec: dict[str, object], field: str) -> None:
    """`true` or `"5"` is refused in words, not read as 1.0 or 5.0 (as a temperature trajectory's)."""
    from smalab.backend.trajectories import TrajectoryError

    with pytest.raises(TrajectoryError, match=f"{field}.*valid number"):
        parse_angle_json(spec)
    ok = {"kind": "steps", "variable": "angle_deg", "steps": [{"angle_deg": 10, "hold_s": 5}]}
    assert parse_angle_json(ok)[0].steps[0].angle_deg == 10.0  # type: ignore[union-attr]  # an int is a number
