"""Joint runs: a joint-angle trajectory planned into each wire's temperature program.

The operator gives a joint-angle trajectory (backend/planning/angle_trajectory.py:
`"variable": "angle_deg"` with a `"joint"`, or a `{"joints": [...]}` list);
the planner (backend/planning/planner.py, period_fit.py) turns it into each
wire's program (NaN where off), its switches, cooling waits and execution
time, or refuses it with the time, the reason and the nearest feasible
version (`PlanRefusal`, a 422 that carries the nearest plan for the operator
to accept: the same trajectory with `stretch`). The run's programs are the
plan's, stored with the run (its index row and its file), so the run never
depends on the planner later; each wire's controller runs its program
(backend/control/segmented.py) and the loop enforces the switch rule
(backend/loop/joint_guard.py). A program that heats both wires of a pair in
one period is refused here, before anything starts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np

from smalab.backend.control.joint import SwitchRule
from smalab.backend.control.program import PLANNED
from smalab.backend.errors import Invalid
from smalab.backend.loop.joint_guard import PairGuard
from smalab.backend.planning.angle_trajectory import parse_angle_json, sample_angle
from smalab.backend.planning.joint_plan import JointPlan, PlannerOptions, PlanRefused
from smalab.backend.planning.kinematics import Unreachable, joint_tables, solve_ik
from smalab.backend.planning.period_fit import plan_joints
from smalab.backend.planning.start_state import JointStart
from smalab.backend.rigfile_joints import CannulaRig
from smalab.backend.trajectories import Sampled, TrajectoryError

RuleName = Literal["paper", "early"]
SIM_COUNTS_PER_DEG = 4096.0 / 360.0  # a camera-sensed joint's angle as the sim reports it


@dataclass(frozen=True)
class JointRequest:
    """What the operator asks of a joint run: the angle trajectory and the switch rule."""

    spec: dict[str, Any]
    rule: RuleName = "paper"
    early_C: float | None = None  # the early switch's hand-over reading, °C
    stretch: bool = False  # accept the time-stretched version (the planner's nearest)

    def switch_rule(self) -> SwitchRule:
        if self.rule == "early":
            if self.early_C is None:
                raise Invalid('the early switch ("rule": "early") needs early_C, °C')
            return SwitchRule(early_C=self.early_C)
        return SwitchRule()


class PlanRefusal(Invalid):
    """A trajectory the cannula cannot follow (422): the time, the reason, the nearest plan."""

    def __init__(self, message: str, t_s: float, nearest: dict[str, Any] | None) -> None:
        super().__init__(message)
        self.t_s = t_s
        self.nearest = nearest
        self.extra = {"t_s": t_s, "nearest": nearest}


def is_angle_spec(spec: object) -> bool:
    """A joint-angle trajectory (not a wire's temperature or strain trajectory)."""
    return isinstance(spec, dict) and ("joints" in spec or spec.get("variable") == "angle_deg")


def require_cannula(cannula: CannulaRig | None) -> CannulaRig:
    if cannula is None:
        raise Invalid(
            "this rig has no joints: a joint-angle trajectory needs a rig file with [[joint]] "
            "sections (rigs/sim-cannula.toml); give the wires temperature or strain trajectories"
        )
    return cannula


class TipUnreachable(Invalid):
    """A tip waypoint the cannula cannot reach within its joints' ranges (422 with the waypoint)."""

    def __init__(self, message: str, waypoint: int, t_s: float) -> None:
        super().__init__(message)
        self.extra = {"waypoint": waypoint, "t_s": t_s}


class TipPathIn(Protocol):
    """A tip path as the API takes it (schemas.joints.TipPath)."""

    waypoints_mm: list[tuple[float, float]]
    t_s: list[float]
    sample_s: float


def tip_path_spec(
    waypoints_mm: Sequence[tuple[float, float]],
    t_s: Sequence[float],
    sample_s: float,
    cannula: CannulaRig | None,
) -> dict[str, Any]:
    """A tip path as a joint-angle trajectory (`{"joints": [a table per joint]}`): the waypoints
    solved by least-squares IK within the joints' ranges (kinematics.joint_tables); refused
    (TipUnreachable) naming the first waypoint out of reach, its time and the nearest point."""
    c = require_cannula(cannula)
    times = [float(t) for t in t_s]
    points = [(float(x), float(y)) for x, y in waypoints_mm]
    try:
        spec = joint_tables(c.cannula, times, points, sample_s)
    except Unreachable as exc:
        i = next((k for k, p in enumerate(points) if not _reachable(c, p)), 0)
        raise TipUnreachable(f"tip path: {exc}", i, times[i]) from None
    except ValueError as exc:
        raise Invalid(f"tip path: {exc}") from None
    for table in spec["joints"]:  # type: ignore[attr-defined]
        table["name"] = "tip path"
    return spec


def _reachable(c: CannulaRig, point: tuple[float, float]) -> bool:
    try:
        solve_ik(c.cannula, point)
    except Unreachable:
        return False
    return True


def parse(spec: dict[str, Any], cannula: CannulaRig | None) -> list[Any]:
    """The angle trajectories, checked against the rig's joints (Invalid in words)."""
    c = require_cannula(cannula)
    try:
        trajs = parse_angle_json(spec)
        for traj in trajs:
            if not traj.joint < len(c.joints):
                raise Invalid(
                    f"joint {traj.joint}: this rig has joints 0 to {len(c.joints) - 1} ({', '.join(c.names)})"
                )
            sample_angle(traj)
    except TrajectoryError as exc:
        raise Invalid(str(exc)) from None
    return trajs


def plan(
    req: JointRequest, cannula: CannulaRig | None, starts: Sequence[JointStart] | None = None
) -> list[JointPlan]:
    """Each joint's plan (raises PlanRefusal with the nearest version, or Invalid), from each
    joint's measured `starts` (else cold at 0°)."""
    c = require_cannula(cannula)
    trajs = parse(req.spec, c)
    options = PlannerOptions(rule=req.switch_rule(), stretch=req.stretch)
    try:
        return plan_joints(trajs, list(c.joints), c.plant, c.period_ms, options, starts)
    except PlanRefused as exc:
        nearest = summary(exc.nearest_plans, c) if exc.nearest_plans is not None else None
        raise PlanRefusal(str(exc), exc.t_s, nearest) from None


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    return [round(float(v), 3) if math.isfinite(float(v)) else None for v in values]


def summary(plans: Sequence[JointPlan], c: CannulaRig) -> dict[str, Any]:
    """The plans as JSON: per joint its wires' programs, switches, waits, times and warnings."""
    joints = []
    for p in plans:
        wires = c.pairs[p.joint]
        joints.append(
            {
                "joint": p.joint,
                "name": c.names[p.joint],
                "wires": list(wires),
                "min_switches": p.min_switches,
                "switches": [{"t_s": s.t_s, "to_wire": wires[s.to_wire]} for s in p.switches],
                "waits": [
                    {
                        "start_s": w.start_s,
                        "end_s": w.end_s,
                        "reason": w.reason,
                        "wires": [wires[k] for k in w.wires],
                    }
                    for w in p.waits
                ],
                "execution_s": p.execution_s,
                "stretched_s": p.stretched_s,
                "warnings": list(p.warnings),
                "peak_C": [v if math.isfinite(v) else None for v in p.peak_C],
                "start": None  # planned for both wires at the room's temperature, the joint at 0°
                if p.start is None
                else {"T_C": [round(v, 2) for v in p.start.T_C], "angle_deg": round(p.start.angle_deg, 3)},
                "t_s": [round(float(t), 3) for t in p.t_s],
                "clock_s": [round(float(t), 3) for t in p.clock_s],
                "angle_ref_deg": _finite_or_none(p.angle_ref_deg),
                "angle_plan_deg": _finite_or_none(p.angle_plan_deg),
                "T_ref_C": [_finite_or_none(p.T_ref_C[:, 0]), _finite_or_none(p.T_ref_C[:, 1])],
            }
        )
    return {
        "joints": joints,
        "execution_s": max((p.execution_s for p in plans), default=0.0),
        "period_ms": c.period_ms,
    }


def check_exclusive(plans: Sequence[JointPlan], c: CannulaRig) -> None:
    """Refuse (Invalid) a plan that heats both wires of a pair in one period."""
    for p in plans:
        both = np.isfinite(p.T_ref_C[:, 0]) & np.isfinite(p.T_ref_C[:, 1])
        if both.any():
            i = int(np.argmax(both))
            a, b = c.pairs[p.joint]
            raise Invalid(
                f"at t = {p.t_s[i]:.1f} s the program heats both wires of joint {c.names[p.joint]} "
                f"(wires {a} and {b}): an antagonistic pair is heated one wire at a time"
            )


def check_pairs(programmed: Sequence[int], c: CannulaRig | None) -> None:
    """A run of per-wire trajectories on a joint rig: never both wires of a pair (Invalid)."""
    if c is None:
        return
    on = set(programmed)
    for name, (a, b) in zip(c.names, c.pairs, strict=True):
        if a in on and b in on:
            raise Invalid(
                f"wires {a} and {b} are joint {name}'s antagonistic pair: a run heats one of them at a "
                'time; give one of them a trajectory, or run a joint-angle trajectory ("joints")'
            )


def stored_programs(
    plans: Sequence[JointPlan], c: CannulaRig, n_wires: int, controller: str
) -> list[dict[str, Any]]:
    """Every wire's program as the run stores it: a planned wire's own temperature program
    (null where off, one value per period), a wire in no planned joint held off."""
    out: list[dict[str, Any]] = [
        {"wire": w, "trajectory_id": None, "trajectory": None, "controller": "off", "kind": "off",
         "duration_s": 0.0, "gains": None}
        for w in range(n_wires)
    ]  # fmt: skip
    for p in plans:
        for side, w in enumerate(c.pairs[p.joint]):
            out[w].update(
                controller=controller,
                kind=PLANNED,
                duration_s=p.execution_s + c.period_ms / 1000.0,
                joint=p.joint,
                program={
                    "t_s": [round(float(t), 3) for t in p.t_s],
                    "T_C": _finite_or_none(p.T_ref_C[:, side]),
                },
            )
    return out


def references(stored: Sequence[dict[str, Any]]) -> list[Sampled | None]:
    """The loop's references from a joint run's stored programs (NaN where a wire is off)."""
    refs: list[Sampled | None] = []
    for p in stored:
        prog = p.get("program")
        if p.get("kind") != PLANNED or prog is None:
            refs.append(None)
            continue
        T = np.array([math.nan if v is None else float(v) for v in prog["T_C"]], dtype=np.float64)
        refs.append(
            Sampled(kind=PLANNED, name=None, duration_s=float(p["duration_s"]),
                    t_s=np.asarray(prog["t_s"], dtype=np.float64), T_C=T)
        )  # fmt: skip
    return refs


def pairs(c: CannulaRig, rule: SwitchRule) -> tuple[PairGuard, ...]:
    """The loop's guard for every pair at the run's rule (each wire's M_f, or the early switch)."""
    return tuple(
        PairGuard(wires, rule.thresholds_C((j.wire_a.M_f_C, j.wire_b.M_f_C)))
        for wires, j in zip(c.pairs, c.joints, strict=True)
    )


def job(req: JointRequest, plans: Sequence[JointPlan], c: CannulaRig) -> dict[str, Any]:
    """What the run keeps of its joints (the index's job, the file's `joint_run` attribute)."""
    rule = req.switch_rule()
    return {
        "joint_run": {
            "trajectory": req.spec,
            "rule": req.rule,
            "early_C": req.early_C,
            "stretch": req.stretch,
            "names": list(c.names),
            "pairs": [list(p) for p in c.pairs],
            "thresholds_C": [list(p.thresholds_C) for p in pairs(c, rule)],
            "mounts": [j.mount for j in c.joints],
            "counts_per_deg": [s.counts_per_deg or SIM_COUNTS_PER_DEG for s in c.sensors],
            "plan": summary(plans, c),
        }
    }


REPLAN_C = 2.0  # a wire this much warmer than planned for at a run's start: re-planned, °C
REPLAN_DEG = 0.5  # a joint this far from the angle planned for: re-planned, deg


def measured_starts(
    row: dict[str, Any], joint: dict[str, Any] | None, c: CannulaRig | None
) -> list[JointStart] | None:
    """Every joint's state in the latest reading (its wires' T_meas_C, its angle from its
    sensor's counts); None without a whole reading (no joints, no row yet, a NaN)."""
    if joint is None or c is None:
        return None
    T, counts = row.get("T_meas_C"), row.get("joint_counts")
    if not isinstance(T, list) or not isinstance(counts, list) or len(counts) != len(c.pairs):
        return None
    starts = []
    for (a, b), n, cpd in zip(c.pairs, counts, joint["counts_per_deg"], strict=True):
        Ta, Tb = T[a], T[b]
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in (Ta, Tb, n)):
            return None
        starts.append(JointStart((float(Ta), float(Tb)), float(n) / float(cpd)))
    return starts


def start_differs(
    measured: Sequence[JointStart], joint: dict[str, Any], planned: Sequence[int], ambient_C: float
) -> str | None:
    """How the measured start of the planned joints differs from the one planned for (a plan's
    own `start`, else both wires at the room's temperature and 0°), in words; None: it does not."""
    assumed = {p["joint"]: p.get("start") for p in joint["plan"]["joints"]}
    said = []
    for k in planned:
        s, was = measured[k], assumed.get(k)
        T0, a0 = (was["T_C"], was["angle_deg"]) if was else ((ambient_C, ambient_C), 0.0)
        for side, wire in enumerate(joint["pairs"][k]):
            if s.T_C[side] > T0[side] + REPLAN_C:
                said.append(f"wire {wire} at {s.T_C[side]:.1f} °C, planned for {T0[side]:.1f} °C")
        if abs(s.angle_deg - a0) > REPLAN_DEG:
            said.append(f"joint {joint['names'][k]} at {s.angle_deg:.1f}°, planned for {a0:.1f}°")
    return "; ".join(said) or None


def start_record(measured: Sequence[JointStart], planned: Sequence[int], why: str | None) -> dict[str, Any]:
    """What a joint run keeps of the state it started in (`joint_run.start`)."""
    return {
        "joints": [
            {
                "joint": k,
                "T_C": [round(v, 2) for v in measured[k].T_C],
                "angle_deg": round(measured[k].angle_deg, 3),
            }
            for k in planned
        ],
        "replanned": why is not None,
        "why": why,
    }
