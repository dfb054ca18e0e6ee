"""The antagonistic joint, headless: planner -> switch rule -> controllers -> joint plant (docs/joints.md).

    python -m benchmarks.joint_figures [--seeds 3]

For smooth joint-angle trajectories and a reversal sequence, with the paper's
wait-for-M_f rule and the early switch (hand over below 36 °C), on the
default simulated joint (RTD noise 0.02 °C, 4096-count encoder): RMS angle
error (measured - reference, once the start-up preheat is over; and over
the tracking periods only: without the cooling waits and, for steps, only at
the setpoints once the plan has arrived), the planner's own
model error, switches used vs the planner's minimum, energy (J), execution
time (s) and the hottest wire (°C). Mean over seeds, range in brackets (the
default controller, `model` without its integral, over --seeds seeds; the
others seed 0).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from benchmarks.machine import describe
from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.joint import SwitchRule
from smalab.backend.control.model import ModelGains
from smalab.backend.planning.angle_trajectory import parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import JointPlan, PlannerOptions
from smalab.backend.planning.joint_run import JointRunOptions, run_joint
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.sim.joint_plant import JointRig

SMOOTH = {
    "ramp 0->30° in 60 s": {
        "kind": "polynomial",
        "variable": "angle_deg",
        "coefficients": [0.0, 0.5],
        "duration_s": 60,
        "sample_s": 0.2,
    },
    "min-jerk 0->25° in 60 s": {
        "kind": "polynomial",
        "variable": "angle_deg",
        "duration_s": 60,
        "sample_s": 0.2,
        "coefficients": [0.0, 0.0, 0.0, 25 * 10 / 60**3, -25 * 15 / 60**4, 25 * 6 / 60**5],
    },
    "cosine 0->-20° in 90 s": {
        "kind": "table",
        "variable": "angle_deg",
        "sample_s": 0.2,
        "t_s": [float(t) for t in np.linspace(0, 90, 46)],
        "values": [float(-10 * (1 - np.cos(np.pi * t / 90))) for t in np.linspace(0, 90, 46)],
    },
}
REVERSALS = {
    "steps 20, 30, -15, 10° (2 reversals)": {
        "kind": "steps",
        "variable": "angle_deg",
        "steps": [
            {"angle_deg": 20, "hold_s": 60},
            {"angle_deg": 30, "hold_s": 60},
            {"angle_deg": -15, "hold_s": 90},
            {"angle_deg": 10, "hold_s": 90},
        ],
    },
    "steps 30, -20° reversing after 20 s (stretched)": {
        "kind": "steps",
        "variable": "angle_deg",
        "steps": [{"angle_deg": 30, "hold_s": 20}, {"angle_deg": -20, "hold_s": 60}],
    },
}
CONTROLLERS = {
    "model, no integral": ModelGains(ki_per_s=0.0),  # joint_run's default
    "model, today's gains": ModelGains(),
    "paper": ModelGains(),  # (unused by the paper's controller)
}
RULES = {"paper (below M_f 28 °C)": SwitchRule(), "early (below 36 °C)": SwitchRule(early_C=36.0)}


def _tracking(plan: JointPlan, steps: bool) -> np.ndarray:
    """Outside the waits; for steps also only where the planner has arrived at the setpoint
    (the paper's step metric: from reaching the setpoint until the next command)."""
    mask = plan.clock_s > 0.0
    for w in plan.waits:
        mask &= ~((plan.t_s >= w.start_s) & (plan.t_s < w.end_s))
    if steps:
        mask &= np.abs(plan.angle_plan_deg - plan.angle_ref_deg) < 0.1
    return mask


def _fmt(values: list[float], digits: int) -> str:
    m = statistics.mean(values)
    if len(values) == 1:
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ({min(values):.{digits}f}–{max(values):.{digits}f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    jr = JointRig()
    knowledge = PlantKnowledge()
    print(describe())
    print(
        "| trajectory | rule | controller | RMS angle error, deg | RMS tracking / at setpoints, deg "
        "| planner's model, deg | switches / minimum | energy, J | execution, s | hottest wire, °C |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    cases = [(n, t, r) for n, t in SMOOTH.items() for r in list(RULES)[:1]]
    cases += [(n, t, r) for n, t in REVERSALS.items() for r in RULES]
    for name, data, rule_name in cases:
        rule = RULES[rule_name]
        plan = plan_joint(
            sample_angle(parse_angle_json(data)[0]),
            jr.joint,
            PlantLimits(),
            PlannerOptions(rule=rule, stretch=True),
        )
        track = _tracking(plan, data["kind"] == "steps")
        model_err = plan.angle_plan_deg[track] - plan.angle_ref_deg[track]
        model_rms = float(np.sqrt(np.mean(model_err**2)))
        for controller, gains in CONTROLLERS.items():
            seeds = range(args.seeds) if controller == "model, no integral" else range(1)
            name_ = "paper" if controller == "paper" else "model"
            runs = [
                run_joint(
                    plan,
                    jr,
                    knowledge,
                    JointRunOptions(controller=name_, rule=rule, seed=s, model_gains=gains),
                )
                for s in seeds
            ]
            print(
                f"| {name} | {rule_name} | {controller} | {_fmt([r.rms_deg() for r in runs], 2)} "
                f"| {_fmt([r.rms_deg(track) for r in runs], 2)} | {model_rms:.2f} "
                f"| {runs[0].switches_used} / {plan.min_switches} "
                f"| {_fmt([sum(r.energy_J) for r in runs], 1)} | {plan.execution_s:.1f} "
                f"| {_fmt([max(r.peak_C) for r in runs], 1)} |"
            )


if __name__ == "__main__":
    main()
