"""Whether the heated wires of several joints fit one PWM period (one supply, section 2.5).

At each plan step every heated wire needs the width whose power holds its
programmed temperature and climbs at the programmed rate: a1(x) R x =
a2 (T - T_amb) + dT/dt (Eqs. 8, 11, 12 inverted), width = P x / I^2. The
windows are laid one after another in whole ticks (backend/control/schedule.py),
so the ticks, each width rounded up, must fit the period.

Refused with the time, the joints and the widths. The nearest feasible
version: where only the rounding overflows, the shortest longer period
that fits (the paper's suggestion); where the widths themselves add up to
more than the period, no period helps (the duty is what heats), and the
supply current that fits is named instead (x = duty I^2 stays, so
I >= sqrt(sum x)).

`plan_joints` first lays the planner's own start-up preheats so they fit:
they are its choice, not the trajectory's, so where several joints preheat
at once it lowers their rate until they share the period. Where the
trajectories' own demand still does not fit, the nearest feasible version
is the same trajectories slowed (time and heating rate stretched together,
so each width's climbing part shrinks): it is planned, and accepted with
`stretch`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from smalab.backend.planning.angle_trajectory import (
    AnglePolynomial,
    AngleSteps,
    AngleTable,
    SampledAngle,
    sample_angle,
)
from smalab.backend.planning.joint_plan import JointPlan, PlannerOptions, PlanRefused
from smalab.backend.planning.planner import plan_joint
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.backend.planning.start_state import JointStart
from smalab.sim import thermal
from smalab.sim.joint_model import JointParams


def widths_ms(plan: JointPlan, plant: PlantLimits, period_ms: float) -> np.ndarray:
    """(n, 2): each wire's width at each plan step, ms (0 where it is off)."""
    T = plan.T_ref_C
    dt = float(plan.t_s[1] - plan.t_s[0]) if len(plan.t_s) > 1 else 0.2
    rate = np.vstack([np.zeros((1, 2)), np.diff(np.nan_to_num(T, nan=plant.ambient_C), axis=0) / dt])
    rate = np.where(np.isnan(T), 0.0, np.maximum(rate, 0.0))
    I2 = plant.current_A**2
    rise = plant.thermal.a2_per_s * (np.nan_to_num(T, nan=plant.ambient_C) - plant.ambient_C) + rate
    rise = np.maximum(rise / plant.thermal.a2_per_s, 0.0)
    x = np.array([[thermal.power_for_rise_fast(float(r), plant.thermal, I2) for r in row] for row in rise])
    return np.where(np.isnan(T), 0.0, x / I2 * period_ms)


STARTUP_MARGIN_C = 0.5  # °C: the shared start-up preheat's margin (the clock is held meanwhile)
SHARES = (2, 3, 4)  # the heating rate divided by these, in turn, to share the period
SLOWER = (1.25, 1.5, 2.0, 3.0, 4.0)  # the nearest version's time stretches, in turn


def check_period(plans: list[JointPlan], plant: PlantLimits, period_ms: float, tick_ms: float = 2.0) -> None:
    """Refuse (PlanRefused) a set of joint plans whose widths do not fit one period."""
    if not plans:
        return
    n = max(len(p.t_s) for p in plans)
    per = []
    for p in plans:
        w = widths_ms(p, plant, period_ms)
        per.append(np.vstack([w, np.zeros((n - len(w), 2))]))
    W = np.stack(per)  # (joints, n, 2)
    ticks = np.ceil(W / tick_ms - 1e-9).sum(axis=(0, 2))
    over = np.flatnonzero(ticks * tick_ms > period_ms + 1e-9)
    if over.size == 0:
        return
    k = int(over[0])
    t = k * float(plans[0].t_s[1] - plans[0].t_s[0]) if len(plans[0].t_s) > 1 else 0.0
    parts = ", ".join(
        f"joint {p.joint} wire {w} {W[j, k, w]:.0f} ms"
        for j, p in enumerate(plans)
        for w in (0, 1)
        if W[j, k, w] > 0
    )
    exact = float(W[:, k, :].sum())
    if exact <= period_ms:
        P = period_ms
        while P <= 1000.0:
            P += tick_ms
            if float(np.ceil(W[:, k, :] * (P / period_ms) / tick_ms - 1e-9).sum()) * tick_ms <= P:
                break
        fix = f"a period of {P:.0f} ms fits them (the rounding to {tick_ms:g} ms ticks is what overflows)"
    else:
        # x = duty I^2 is what heats; the windows fit when sum(x) / I^2 <= 1 (with the rounding's room)
        x_sum = exact / period_ms * plant.current_A**2
        amps = math.ceil(100.0 * math.sqrt(x_sum * (1.0 + len(plans) * 2 * tick_ms / period_ms))) / 100.0
        fix = (
            f"no period fits (they need {exact / period_ms:.1%} of any period); "
            f"a supply of {amps:.2f} A would fit them"
        )
    raise PlanRefused(
        f"at t = {t:.1f} s the heated wires need {exact:.0f} ms of the {period_ms:.0f} ms period "
        f"({parts}): {fix}",
        t,
        None,
    )


def _plan_each(
    refs: list[SampledAngle],
    joints: list[JointParams],
    plant: PlantLimits,
    o: PlannerOptions,
    starts: Sequence[JointStart] | None,
) -> list[JointPlan]:
    at = [None if starts is None else starts[r.joint] for r in refs]
    return [plan_joint(r, joints[r.joint], plant, o, s) for r, s in zip(refs, at, strict=True)]


def _lagging(plans: list[JointPlan]) -> int:
    return sum(1 for p in plans if any("behind" in w for w in p.warnings))


def _fitting(
    refs: list[SampledAngle],
    joints: list[JointParams],
    plant: PlantLimits,
    o: PlannerOptions,
    starts: Sequence[JointStart] | None,
    period_ms: float,
    base: list[JointPlan] | None = None,
) -> list[JointPlan] | PlanRefused:
    """The plans, the joints sharing the period, or the refusal of the last (most shared) try.

    In turn: as planned; the start-up preheats (the clock held: the planner's own choice)
    climbing at 1/share of the rate, to within STARTUP_MARGIN_C of where they move the joint;
    every climb at 1/share, taken only where the joints still follow their references (no
    more of them behind than at the full rate)."""
    base = base if base is not None else _plan_each(refs, joints, plant, o, starts)
    close = replace(o, startup_margin_C=min(o.preheat_margin_C, STARTUP_MARGIN_C))
    options = [replace(close, startup_rate_C_per_s=o.max_rate_C_per_s / k) for k in SHARES]
    options += [replace(close, max_rate_C_per_s=o.max_rate_C_per_s / k) for k in SHARES]
    refusal = PlanRefused("the joints fall behind their references when they share the period", 0.0, None)
    for opt in (None, *options):
        try:
            plans = base if opt is None else _plan_each(refs, joints, plant, opt, starts)
            if _lagging(plans) > _lagging(base):
                continue
            check_period(plans, plant, period_ms)
        except PlanRefused as exc:
            refusal = exc
            continue
        return plans
    return refusal


def _slowed(ref: SampledAngle, factor: float) -> SampledAngle:
    return replace(ref, t_s=ref.t_s * factor, duration_s=ref.duration_s * factor)


def plan_joints(
    trajectories: list[AngleSteps | AnglePolynomial | AngleTable],
    joints: list[JointParams],
    plant: PlantLimits,
    period_ms: float,
    options: PlannerOptions | None = None,
    starts: Sequence[JointStart] | None = None,
) -> list[JointPlan]:
    """Each joint's plan (its trajectory's `joint` indexes `joints`), then the period fit over them all.
    `starts`: each joint's measured start (planning/start_state.py), else cold at 0°.

    Raises PlanRefused: the first joint that cannot follow its trajectory, or the period (with
    every joint's plan of the nearest version, slowed, in `nearest_plans`; planned when
    `options.stretch`).
    """
    o = options or PlannerOptions()
    for traj in trajectories:
        if not 0 <= traj.joint < len(joints):
            raise PlanRefused(f"joint {traj.joint}: the rig has joints 0 to {len(joints) - 1}", 0.0, None)
    refs = [sample_angle(t) for t in trajectories]
    base = _plan_each(refs, joints, plant, o, starts)  # a joint's own refusal first
    refusal = _fitting(refs, joints, plant, o, starts, period_ms, base)
    if not isinstance(refusal, PlanRefused):
        return refusal
    for factor in SLOWER:
        slow = replace(o, max_rate_C_per_s=o.max_rate_C_per_s / factor, stretch=True)
        nearest = _fitting([_slowed(r, factor) for r in refs], joints, plant, slow, starts, period_ms)
        if isinstance(nearest, PlanRefused):
            continue
        why = f"played {factor:g} times slower: at its own speed the joints' widths overflow the period"
        nearest = [replace(p, warnings=(*p.warnings, why)) for p in nearest]
        if o.stretch:
            return nearest
        total = max(p.execution_s for p in nearest)
        raise PlanRefused(
            f"{refusal}; nearest: the same trajectories {factor:g} times slower, the wires heated "
            f"at most {slow.max_rate_C_per_s:.2f} °C/s ({total:.1f} s in all)",
            refusal.t_s,
            nearest[0],
            tuple(nearest),
        )
    raise PlanRefused(
        f"{refusal}; nearest: none (not even {SLOWER[-1]:g} times slower do they fit: the wires' "
        "holding alone needs more than the period)",
        refusal.t_s,
        None,
    )
