"""The joint planner: a joint-angle trajectory -> each wire's temperature program.

Pure: the joint's quasi-static model (sim/joint_model.py, the hysteretic wires
of sim/hysteresis.py) is run forward along the reference, as the plan would
drive it. A one-way wire moves the joint only toward itself and only while it
heats, so each monotone run of the reference belongs to one wire and the
fewest switches are the reference's reversals (the paper, section 1:
"minimum number of switching ... can be given as a constraint").

At a reversal the paper's rule (backend/control/joint.py) holds: the heated
wire is switched off and its antagonist is heated only once it has cooled
below its M_f (or the early-switch threshold). The planner looks ahead: during
the hold before a reversal it starts that cooling early enough for the
antagonist to be preheated to just below where it starts to move the joint
(at the quasi-static 1.6 °C/s, section 3.2) when the reference reverses.
Passive cooling is Eq. 8 with no input: T_amb + (T - T_amb) exp(-a2 t).

Refused, with the time and the reason in words, and the nearest feasible
version (`PlanRefused.nearest`): an angle outside the joint's reach (nearest:
clipped), a reversal sooner than the cooling allows (nearest: the reference
held at each reversal as long as it needs, i.e. time-stretched).

The plan, its options and the refusal: `backend/planning/joint_plan.py`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from smalab.backend.planning.angle_trajectory import SampledAngle
from smalab.backend.planning.joint_plan import JointPlan, PlannerOptions, PlanRefused, Switch, Wait
from smalab.backend.planning.quasi_static import PlantLimits, march, move_threshold_C, reach_deg, reached
from smalab.backend.planning.start_state import JointStart, at_rest
from smalab.sim import joint_model
from smalab.sim.joint_model import JointParams

Array = NDArray[np.float64]
LAG_DEG = 0.5  # a plan this far behind a sample when the next one comes is warned of, deg
SETTLE_ABOVE_ROOM_C = 0.5  # a hot start wire cools to its threshold only if that is this far above the room


def moves(ref: SampledAngle, start_deg: float, tol_deg: float) -> list[tuple[float, int]]:
    """(time, side) of each sample that moves the reference: side 0 up (wire a), 1 down."""
    out = []
    prev = start_deg
    for t, a in zip(ref.t_s, ref.angle_deg, strict=True):
        if abs(a - prev) > tol_deg:
            out.append((float(t), 0 if a > prev else 1))
            prev = float(a)
    return out


def reversals(mv: list[tuple[float, int]]) -> list[tuple[float, int]]:
    """The moves whose direction differs from the one before: each needs a switch."""
    return [m for i, m in enumerate(mv) if i > 0 and m[1] != mv[i - 1][1]]


def plan_joint(
    ref: SampledAngle,
    p: JointParams,
    plant: PlantLimits,
    o: PlannerOptions | None = None,
    start: JointStart | None = None,
) -> JointPlan:
    """The plan for one joint (raises PlanRefused), from `start` (planning/start_state.py:
    the wires above their hand-over threshold cooled first) or, without, both wires at the room's
    temperature and the joint at rest at 0°."""
    o = o or PlannerOptions()
    T_top = min(o.max_temperature_C, plant.hottest_C - 2.0)
    lo, hi = reach_deg(p, T_top, plant.ambient_C)
    outside = np.flatnonzero((ref.angle_deg < lo) | (ref.angle_deg > hi))
    if outside.size:
        i = int(outside[0])
        clipped = replace(ref, angle_deg=np.clip(ref.angle_deg, lo, hi))
        nearest = None
        try:
            nearest = plan_joint(clipped, p, plant, o, start)
        except PlanRefused as exc:
            nearest = exc.nearest
        raise PlanRefused(
            f"at t = {ref.t_s[i]:.1f} s joint {ref.joint}'s angle {ref.angle_deg[i]:.1f}° is outside "
            f"its reach {lo:.1f} … {hi:.1f}° (one wire at {T_top:.0f} °C against the other cold); "
            "nearest: the angles clipped",
            float(ref.t_s[i]),
            nearest,
        )
    thr = o.rule.thresholds_C((p.wire_a.M_f_C, p.wire_b.M_f_C))
    rev = reversals(moves(ref, start.angle_deg if start else 0.0, o.tol_deg))
    if rev and min(thr) <= plant.ambient_C:
        raise PlanRefused(
            f"at t = {rev[0][0]:.1f} s joint {ref.joint}'s angle reverses, but in a "
            f"{plant.ambient_C:.1f} °C room a wire never cools below its hand-over threshold "
            f"{min(thr):.1f} °C (M_f, or the early switch's): no reversal can be planned; "
            "nearest: none (a cooler room, or an early switch above the room)",
            rev[0][0],
            None,
        )
    plan, first_late = _run(ref, p, plant, o, T_top, start)
    if first_late is not None and not o.stretch:
        nearest = _run(ref, p, plant, replace(o, stretch=True), T_top, start)[0]
        t_late, why = first_late
        raise PlanRefused(
            f"at t = {t_late:.1f} s joint {ref.joint}'s angle reverses sooner than the cooling allows: "
            f"{why}; "
            f"nearest: the same trajectory held {plan.stretched_s:.1f} s longer at its reversals "
            f"({nearest.execution_s:.1f} s in all)",
            t_late,
            nearest,
        )
    return plan


def _run(
    ref: SampledAngle,
    p: JointParams,
    plant: PlantLimits,
    o: PlannerOptions,
    T_top: float,
    start: JointStart | None = None,
) -> tuple[JointPlan, tuple[float, str] | None]:
    mv = moves(ref, start.angle_deg if start else 0.0, o.tol_deg)
    rev = reversals(mv)
    mv_t = [m[0] for m in mv]
    thr = o.rule.thresholds_C((p.wire_a.M_f_C, p.wire_b.M_f_C))
    dt = o.dt_s
    state = joint_model.assembled(p) if start is None else at_rest(p, start.angle_deg)
    T = [plant.ambient_C, plant.ambient_C] if start is None else list(start.T_C)
    active: int | None = None
    # A wire left hot (above its hand-over threshold) first cools, both off (start_state.py);
    # one whose threshold the room never cools it below is taken as it is.
    settle_C = [thr[w] if thr[w] > plant.ambient_C + SETTLE_ABOVE_ROOM_C else math.inf for w in (0, 1)]
    phase = "settle" if any(T[w] > settle_C[w] for w in (0, 1)) else "follow"
    pending = 0
    T_move = math.inf
    c = 0.0  # the trajectory's clock
    k_t = 0  # plan steps so far (t = k_t dt)
    k_c = 0  # of which the clock ran
    t = 0.0
    move_at: dict[float, float] = {}
    rows: list[tuple[float, float, float, float, float, float]] = []
    peak_sigma = [0.0, 0.0]
    switches: list[Switch] = []
    waits: list[Wait] = []
    warnings: list[str] = []
    wait_start = 0.0
    stretched = 0.0
    first_late: tuple[float, str] | None = None
    behind_from: float | None = None
    worst_lag = 0.0
    horizon = ref.duration_s
    limit_s = 20.0 * horizon + 3600.0

    def side_at(clock: float) -> int | None:
        k = int(np.searchsorted(mv_t, clock + 1e-9, side="right")) - 1
        return mv[k][1] if k >= 0 else None

    start_at = math.inf  # when the first wire's preheat begins (clock time)
    angle0 = start.angle_deg if start else 0.0
    moved = False  # whether the joint has left its start angle

    def begin() -> None:  # start-up: preheat the first wire to just below where it moves the joint
        nonlocal T_move, start_at, active, pending, phase
        first = mv[0][1]
        T_move = move_threshold_C(state, first, T[first], T[1 - first], p)
        margin = o.preheat_margin_C if o.startup_margin_C is None else o.startup_margin_C
        t_heat = max(T_move - margin - T[first], 0.0) / o.startup_rate
        start_at = mv[0][0] - t_heat - o.lookahead_margin_s
        if start_at <= 0.0:  # at once, the clock held until it is done (as today's --preheat)
            active, pending, phase = first, first, "preheat"

    if mv and phase != "settle":
        begin()
    while c < horizon - 1e-9 and t < limit_s:
        target = ref.at(c)
        seg = side_at(c)
        prog: list[float] = [math.nan, math.nan]
        if phase == "follow" and active is None and mv and c >= start_at - 1e-9:
            active = pending = mv[0][1]
            phase, wait_start = "preheat", t  # in time for the first move: the clock runs on
        if phase == "follow":
            if active is None and seg is not None:
                active = seg
            if active is not None and seg is not None and seg != active:
                phase, pending, wait_start = "cooling", seg, t
            elif active is not None:
                nxt = next((r for r in rev if r[0] > c + 1e-9), None)
                held = nxt is not None and next((m for m in mv_t if m > c + 1e-9), None) == nxt[0]
                if held and nxt is not None and reached(state.angle_deg, target, active, o.tol_deg):
                    other = 1 - active
                    t_cool = plant.cooling_time_s(T[active], thr[active])
                    if nxt[0] not in move_at:  # where the antagonist will start to move the joint
                        move_at[nxt[0]] = move_threshold_C(state, other, plant.ambient_C, thr[active], p)
                    T_other_then = plant.cooled(T[other], t_cool)
                    t_heat = (
                        max(move_at[nxt[0]] - o.preheat_margin_C - T_other_then, 0.0) / o.max_rate_C_per_s
                    )
                    if c + t_cool + t_heat + o.lookahead_margin_s >= nxt[0]:
                        phase, pending, wait_start = "cooling", nxt[1], t
        if phase == "settle":  # both off; the joint taken to hold its measured angle meanwhile
            T = [plant.cooled(T[0], dt), plant.cooled(T[1], dt)]
            if all(T[w] <= settle_C[w] for w in (0, 1)):
                hot = [w for w in (0, 1) if start is not None and start.T_C[w] > settle_C[w]]
                names = " and ".join(f"wire {w} cooling below {thr[w]:.1f} °C" for w in hot)
                waits.append(Wait(0.0, t + dt, f"{names}: left hot by the run before", tuple(hot)))
                phase, wait_start = "follow", t + dt
                if mv:
                    begin()
        elif phase == "follow" and active is not None:
            other = 1 - active
            T[other] = plant.cooled(T[other], dt)
            # until the joint first moves, the wire climbs its dead band at the start-up rate too
            moved = moved or abs(state.angle_deg - angle0) > o.tol_deg
            rate = o.startup_rate if not (switches or moved) else o.max_rate_C_per_s
            T_hi = min(T[active] + rate * dt, T_top)
            state, T[active] = march(
                state, active, T[active], T[other], target, T_hi, p, o.tol_deg, o.march_C
            )
            prog[active] = T[active]
            # Behind only where the wire has not reached a sample by the time the next one
            # comes (a zero-order-hold ramp jumps each sample_s: right after a jump it is behind).
            lag = abs(state.angle_deg - target) if ref.kind != "steps" else 0.0
            if lag > LAG_DEG and ref.at(c + dt) != target:
                behind_from = c if behind_from is None else behind_from
                worst_lag = max(worst_lag, lag)
        else:
            if phase == "cooling":
                T = [plant.cooled(T[0], dt), plant.cooled(T[1], dt)]
                assert active is not None
                if T[active] <= thr[active]:
                    waits.append(
                        Wait(
                            wait_start, t + dt, f"wire {active} cooling below {thr[active]:.1f} °C", (active,)
                        )
                    )
                    active, phase, wait_start = pending, "preheat", t + dt
                    switches.append(Switch(t + dt, pending))
                    T_move = move_threshold_C(state, pending, T[pending], T[1 - pending], p)
            elif phase in ("preheat", "ready"):
                assert active is not None
                T[1 - active] = plant.cooled(T[1 - active], dt)
                margin = o.preheat_margin_C
                if not switches and o.startup_margin_C is not None:
                    margin = o.startup_margin_C
                goal = T_move - margin
                rate = o.startup_rate if not switches else o.max_rate_C_per_s
                T[active] = min(max(T[active], min(T[active] + rate * dt, goal)), T_top)
                prog[active] = T[active]
                if phase == "preheat" and T[active] >= goal - 1e-9:
                    phase = "ready"
                    waits.append(
                        Wait(wait_start, t + dt, f"wire {active} preheating to {goal:.1f} °C", (active,))
                    )
                if phase == "ready" and (seg == active or (seg is None and not switches)):
                    phase = "follow"
            state = joint_model.equilibrium(state, T[0], T[1], p)
        rows.append((t, c, target, state.angle_deg, prog[0], prog[1]))
        peak_sigma = [max(peak_sigma[0], state.sigma_a_MPa), max(peak_sigma[1], state.sigma_b_MPa)]
        k_t += 1
        t = k_t * dt
        starting = not switches and phase in ("settle", "preheat", "ready") and not rows_moved(rows)
        wants_to_move = side_at((k_c + 1) * dt) == pending and phase in ("cooling", "preheat")
        if starting:
            pass  # the start-up preheat: the clock waits, as today's --preheat does
        elif wants_to_move:
            stretched += dt
            if first_late is None:
                t_rev = max((r[0] for r in rev if r[0] <= (k_c + 1) * dt + 1e-9), default=c)
                first_late = (t_rev, _late_reason(active, pending, T, thr, T_move, phase, plant, o))
        else:
            k_c += 1
            c = k_c * dt
    if behind_from is not None:
        warnings.append(
            f"from t = {behind_from:.1f} s the reference moves faster than the wire can follow at "
            f"{o.max_rate_C_per_s:.2g} °C/s: up to {worst_lag:.1f}° behind when the next sample comes"
        )
    arr = np.array(rows, dtype=np.float64).reshape(-1, 6)
    plan = JointPlan(
        joint=ref.joint,
        t_s=arr[:, 0],
        clock_s=arr[:, 1],
        angle_ref_deg=arr[:, 2],
        angle_plan_deg=arr[:, 3],
        T_ref_C=arr[:, 4:6],
        switches=tuple(switches),
        waits=tuple(waits),
        min_switches=len(rev),
        stretched_s=stretched,
        warnings=tuple(warnings),
        peak_stress_MPa=(peak_sigma[0], peak_sigma[1]),
        start=start,
    )
    return plan, first_late


def rows_moved(rows: list[tuple[float, float, float, float, float, float]]) -> bool:
    """Whether the clock has left 0 (the start-up preheat is over)."""
    return bool(rows) and rows[-1][1] > 0.0


def _late_reason(
    active: int | None,
    pending: int,
    T: list[float],
    thr: tuple[float, float],
    T_move: float,
    phase: str,
    plant: PlantLimits,
    o: PlannerOptions,
) -> str:
    old = 1 - pending
    if phase == "cooling":
        t_cool = plant.cooling_time_s(T[old], thr[old])
        return (
            f"wire {old} is at {T[old]:.1f} °C and needs {t_cool:.1f} s more to cool below {thr[old]:.1f} °C "
            f"before wire {pending} may be heated"
        )
    need = max(T_move - o.preheat_margin_C - T[pending], 0.0) / o.max_rate_C_per_s
    return (
        f"wire {pending} is at {T[pending]:.1f} °C and needs {need:.1f} s more to reach "
        f"{T_move:.1f} °C where it moves the joint"
    )
