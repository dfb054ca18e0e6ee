"""A joint run's recorded joints read back: angles, references, moments and figures.

From a run file's `joint_counts` (each joint's angle sensor, per tick) and its
`joint_run` attribute (backend/instrument/joint_runs.py: the pairs, each
sensor's counts per degree, the plan): the measured angle (deg), the plan's
reference angle (deg, NaN outside the plan), and the external moment on each
joint estimated once a PWM period from the wires' readings and the measured
angle (sim/joint_sensing.py, which must follow the run from its start),
held over the period, with its uncertainty. The figures per joint: RMS angle
error once the plan's start-up preheat is over (its clock > 0, as
backend/planning/joint_run.py counts it) and, as docs/joints.md's "tracking / at
setpoints", only where the plan is at its reference (the warning's), the switches used against the
plan's minimum, and the pair's energy (J, I^2 R per closed tick).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.sim import joint_model, joint_sensing
from smalab.sim.joint_model import JointParams
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]
COLUMNS = ("joint_counts", "angle_deg", "angle_ref_deg", "moment_Nmm", "moment_u_Nmm")  # (n, joints) each


def _plan_of(joint_run: dict[str, Any], k: int) -> dict[str, Any] | None:
    return next((p for p in joint_run["plan"]["joints"] if p["joint"] == k), None)


def _hold(t_plan: Array, values: Array, t: Array) -> Array:
    """Zero-order hold of the plan's per-period values at times t (NaN outside the plan)."""
    i = np.searchsorted(t_plan, t + 1e-9, side="right") - 1
    ok = (i >= 0) & (t < t_plan[-1] + (t_plan[1] - t_plan[0] if len(t_plan) > 1 else 0.2) - 1e-9)
    out = np.full(len(t), np.nan)
    out[ok] = values[i[ok]]
    return out


def _as_array(values: list[float | None]) -> Array:
    return np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)


def columns(
    joint_run: dict[str, Any], cols: dict[str, NDArray[Any]], rig: RigParams, wire: WireParams, per: int
) -> dict[str, Array]:
    """The joint columns of a run file's table, (n, joints) each."""
    counts = np.asarray(cols["joint_counts"], dtype=np.float64)
    n, J = counts.shape
    cpd = np.asarray(joint_run["counts_per_deg"], dtype=np.float64)
    angle = counts / cpd
    t_traj = np.asarray(cols["t_traj_s"], dtype=np.float64)
    ref = np.full((n, J), np.nan)
    M = np.full((n, J), np.nan)
    Mu = np.full((n, J), np.nan)
    T = np.asarray(cols["T_meas_C"], dtype=np.float64)
    mounts = joint_run.get("mounts") or [0.5] * J
    for k in range(J):
        plan = _plan_of(joint_run, k)
        if plan is not None:
            ref[:, k] = _hold(np.asarray(plan["t_s"]), _as_array(plan["angle_ref_deg"]), t_traj)
        a, b = joint_run["pairs"][k]
        p = JointParams(wire, wire, float(mounts[k]))
        est = joint_model.assembled(p)
        quantum = math.radians(1.0 / float(cpd[k]))
        for end in range(per - 1, n, per):  # each period's last tick: the readings it ends on
            e = joint_sensing.estimate_moment(
                est, float(T[end, a]), float(T[end, b]), math.radians(angle[end, k]), p,
                noise_C=rig.rtd.noise_C, angle_quantum_rad=quantum,
            )  # fmt: skip
            est = e.state
            M[end - per + 1 : end + 1, k] = e.moment_Nmm
            Mu[end - per + 1 : end + 1, k] = e.uncertainty_Nmm
    return {
        "joint_counts": counts,
        "angle_deg": angle,
        "angle_ref_deg": ref,
        "moment_Nmm": M,
        "moment_u_Nmm": Mu,
    }


def switches_used(switch: NDArray[Any], pair: tuple[int, int], per: int) -> int:
    """How often the heating went over to the other wire of the pair (periods heating neither skipped)."""
    n = (len(switch) // per) * per
    on: list[list[bool]] = np.asarray(switch[:n, list(pair)].reshape(-1, per, 2).any(axis=1)).tolist()
    sides = [0 if a else 1 for a, b in on if a or b]
    return sum(1 for x, y in zip(sides, sides[1:], strict=False) if x != y)


def figures(
    joint_run: dict[str, Any],
    cols: dict[str, NDArray[Any]],
    joint_cols: dict[str, Array],
    rig: RigParams,
    per: int,
) -> list[dict[str, Any]]:
    """Per joint: RMS angle error, switches used and planned, energy of its pair (J)."""
    out = []
    switch = np.asarray(cols["switch"], dtype=np.bool_)
    t_traj = np.asarray(cols["t_traj_s"], dtype=np.float64)
    joule_per_tick = rig.current_A**2 * rig.thermal.R_ohm * rig.tick_s
    for k, pair in enumerate(joint_run["pairs"]):
        a, b = int(pair[0]), int(pair[1])
        plan = _plan_of(joint_run, k)
        err = joint_cols["angle_deg"][:, k] - joint_cols["angle_ref_deg"][:, k]
        mask = np.isfinite(err)
        if plan is not None:
            clock = _hold(np.asarray(plan["t_s"]), np.asarray(plan["clock_s"], dtype=np.float64), t_traj)
            mask &= clock > 0.0
        rms = float(math.sqrt(np.mean(err[mask] ** 2))) if mask.any() else None
        tracking = mask & _at_plan(plan, t_traj) if plan is not None else np.zeros_like(mask)
        rms_tracking = float(math.sqrt(np.mean(err[tracking] ** 2))) if tracking.any() else None
        # the warning judges the figure where the plan is at the reference; the whole run's only
        # when there is none (no plan, or a plan never within PLAN_AT_REF_DEG), and says which
        judged, where = (rms_tracking, AT_PLAN) if rms_tracking is not None else (rms, "")
        both = bool((switch[:, a] & switch[:, b]).any())
        out.append(
            {
                "joint": k,
                "name": joint_run["names"][k],
                "wires": [a, b],
                "rms_angle_error_deg": rms,
                "rms_angle_error_tracking_deg": rms_tracking,
                "switches_used": switches_used(switch, (a, b), per),
                "switches_planned": plan["min_switches"] if plan is not None else 0,
                "energy_J": float(switch[:, [a, b]].sum()) * joule_per_tick,
                "peak_C": float(np.nanmax(np.asarray(cols["T_meas_C"])[:, [a, b]])),
                "both_wires_on": both,  # never, by the loop's guard
                "warnings": followed_warnings(
                    judged, joint_cols["angle_deg"][mask, k], joint_cols["angle_ref_deg"][mask, k], where
                ),
            }
        )
    return out


PLAN_AT_REF_DEG = 0.1  # the plan's angle within this of its reference: the plan has arrived
AT_PLAN = " where its plan is at the reference"


def _at_plan(plan: dict[str, Any], t: Array) -> NDArray[np.bool_]:
    """Ticks outside the plan's waits (cooling, preheating, settling) where its own angle is
    within PLAN_AT_REF_DEG of the reference: docs/joints.md's "tracking / at setpoints" (for
    steps the paper's step metric, from reaching a setpoint to the next; the rise to each step
    and the waits are the plan's, not an error of following it). Unlike the benchmark, which
    knows the trajectory's kind, it applies the 0.1° test to every reference: on a smooth one
    it leaves out the few ticks where the plan itself lags."""
    ok = np.ones(len(t), dtype=np.bool_)
    for w in plan.get("waits", []):
        ok &= ~((t >= float(w["start_s"])) & (t < float(w["end_s"])))
    gap = np.abs(_as_array(plan["angle_plan_deg"]) - _as_array(plan["angle_ref_deg"]))
    with np.errstate(invalid="ignore"):
        ok &= _hold(np.asarray(plan["t_s"]), gap, t) < PLAN_AT_REF_DEG
    return ok


RMS_WARN_DEG = 2.0  # a joint's RMS angle error where its plan is at the reference above this is said
# (model reaches 0.3-1.1° there, steps included: docs/joints.md)
MOVED_DEG = 0.5  # a joint that stayed within this of its start angle never moved


def followed_warnings(rms: float | None, angle: Array, ref: Array, where: str = "") -> list[str]:
    """Why a joint run that ended "complete" did not do what was asked: the joint never moved
    while its reference did, or its RMS angle error is over RMS_WARN_DEG (`where` says which
    figure rms is: AT_PLAN, or "" for the run's once its preheat is over)."""
    out: list[str] = []
    ok = np.isfinite(angle) & np.isfinite(ref)
    if not ok.any():
        return out
    a, r = angle[ok], ref[ok]
    ref_span = float(np.max(np.abs(r - r[0])))
    moved = float(np.max(np.abs(a - a[0])))
    if ref_span > MOVED_DEG and moved <= MOVED_DEG:
        out.append(
            f"the joint never moved (within {moved:.2f}° of its start) while its reference moved "
            f"{ref_span:.1f}°: its wires were never heated far enough (on this rig the paper "
            "controller's widths are too short; joint runs use model: docs/joints.md)"
        )
    if rms is not None and rms > RMS_WARN_DEG:
        out.append(
            f"RMS angle error {rms:.1f}°{where} is over {RMS_WARN_DEG:g}°: the joint did not follow its "
            "reference"
        )
    return out
