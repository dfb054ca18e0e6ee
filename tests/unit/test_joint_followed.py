"""A joint run that ended "complete" without its joint doing what was asked says so in its
figures (issue 11 review: the paper controller's run left the joint at 0° and ended complete)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from smalab.backend.instrument.joint_tables import RMS_WARN_DEG, figures, followed_warnings
from smalab.sim.params import RigParams


def test_a_joint_that_never_moved_is_warned_of() -> None:
    ref = np.linspace(0.0, 15.0, 200)
    still = np.full(200, 0.02)
    rms = float(np.sqrt(np.mean((still - ref) ** 2)))
    warnings = followed_warnings(rms, still, ref)
    assert len(warnings) == 2
    assert "never moved" in warnings[0] and "15.0°" in warnings[0]
    assert f"over {RMS_WARN_DEG:g}°" in warnings[1]


def test_a_joint_that_followed_has_no_warning() -> None:
    ref = np.linspace(0.0, 15.0, 200)
    followed = ref + 0.3 * np.sin(np.arange(200))
    rms = float(np.sqrt(np.mean((followed - ref) ** 2)))
    assert followed_warnings(rms, followed, ref) == []
    held = np.zeros(50)  # a reference that holds: not moving is right
    assert followed_warnings(0.0, held, held) == []


def _step_run(measured: np.ndarray, t: np.ndarray, plan_angle: np.ndarray, ref: np.ndarray) -> dict[str, Any]:
    """One joint's figures for a synthetic run: a plan per 0.2 s period, one tick per period."""
    joint_run = {
        "pairs": [[0, 1]],
        "names": ["proximal"],
        "plan": {
            "joints": [
                {
                    "joint": 0,
                    "t_s": t.tolist(),
                    "clock_s": (t + 0.2).tolist(),  # the preheat is over from the start
                    "angle_ref_deg": ref.tolist(),
                    "angle_plan_deg": plan_angle.tolist(),
                    "waits": [{"start_s": 30.0, "end_s": 34.0, "reason": "cooling", "wires": [1]}],
                    "min_switches": 0,
                }
            ]
        },
    }
    n = len(t)
    cols = {"switch": np.zeros((n, 2), dtype=np.bool_), "t_traj_s": t, "T_meas_C": np.full((n, 2), 40.0)}
    joint_cols = {"angle_deg": measured[:, None], "angle_ref_deg": ref[:, None]}
    return figures(joint_run, cols, joint_cols, RigParams(n_wires=2), per=1)[0]


def test_a_step_reference_is_judged_where_its_plan_has_arrived() -> None:
    """The rise to each step is the plan's (a one-way wire heats at a few degrees a second), not
    an error of following it: a joint that follows its plan to the digit is not warned of, though
    its RMS over the whole run is well over 2°; one that stops halfway is."""
    t = np.arange(0.0, 60.0, 0.2)
    ref = np.where(t < 20.0, 20.0, 30.0)
    plan_angle = np.minimum(ref, np.where(t < 20.0, 2.0 * t, 20.0 + 2.0 * (t - 20.0)))  # 2°/s rises
    in_wait = (t >= 30.0) & (t < 34.0)  # the plan at its reference there: only the wait leaves it out
    followed_angle = plan_angle + 0.05
    followed_angle[in_wait] = 26.0  # 4° off inside the wait
    followed = _step_run(followed_angle, t, plan_angle, ref)
    assert followed["rms_angle_error_deg"] > RMS_WARN_DEG  # the rises
    assert followed["rms_angle_error_tracking_deg"] == pytest.approx(0.05, abs=1e-9)
    assert followed["warnings"] == []
    stuck = _step_run(np.where(in_wait, 30.0, np.minimum(plan_angle, 25.0)), t, plan_angle, ref)
    # counted: 10-20 s at 20° (no error), 25-30 s and 34-60 s 5° short (the wait left out)
    assert stuck["rms_angle_error_tracking_deg"] == pytest.approx(5.0 * np.sqrt(155 / 205), abs=1e-9)
    assert len(stuck["warnings"]) == 1 and "where its plan is at the reference" in stuck["warnings"][0]


def test_without_a_tick_at_the_plan_the_warning_says_it_judged_the_whole_run() -> None:
    t = np.arange(0.0, 30.0, 0.2)
    ref = np.full(len(t), 20.0)
    plan_angle = np.minimum(ref - 0.5, t)  # a plan that never gets within 0.1° of its reference
    fig = _step_run(np.zeros(len(t)) + 10.0, t, plan_angle, ref)
    assert fig["rms_angle_error_tracking_deg"] is None
    over = [w for w in fig["warnings"] if "is over" in w]
    words = f"RMS angle error 10.0° is over {RMS_WARN_DEG:g}°: the joint did not follow its reference"
    assert over == [words]
