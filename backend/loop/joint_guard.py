"""The switch rule, enforced in the loop for every antagonistic pair (pure: no clock, no I/O).

Each PWM period the run's program gives every wire its width; on a rig with
joints the loop passes those widths through `guard` before it lays the
windows. For each pair it applies the paper's rule (section 1;
`backend/control/joint.py`'s `joint_step`): the wire asked for (width > 0) is
heated only if it is the pair's active wire, or the active wire reads below
its hand-over threshold (its M_f, or the early switch's); until then both are
off. A period that asks for both wires of a pair heats only the active one
(the first asked, when none is active yet): never both in one period,
whatever the program. The run's creation refuses such a program
(`backend/instrument/joint_runs.py`); this is the loop's own guarantee.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from smalab.backend.control.joint import JointState, Side, heated_side, joint_step
from smalab.sim.params import RigParams


@dataclass(frozen=True)
class PairGuard:
    """One joint's pair: the rig wire indices (a, b) and each wire's hand-over threshold, °C."""

    wires: tuple[int, int]
    thresholds_C: tuple[float, float]


@dataclass(frozen=True)
class Guarded:
    widths_ms: list[float]
    states: tuple[JointState, ...]
    waiting: tuple[bool, ...]  # per pair: a wire was asked for and held off until the other cools
    both_asked: tuple[bool, ...]  # per pair: the program asked for both wires this period


def rig_pairs(rig: RigParams) -> tuple[PairGuard, ...]:
    """The rig's pairs at the paper's rule: each wire hands over below its M_f, °C."""
    M_f = rig.true_wire.M_f_C
    return tuple(PairGuard(j.wires, (M_f, M_f)) for j in rig.joints)


def ring_joints(counts: tuple[int, ...] | None, n_joints: int) -> tuple[tuple[int, ...], ...]:
    """The ring row's `joint_counts` field: none on a rig without joints, zeros where unread."""
    if not n_joints:
        return ()
    return (counts if counts is not None and len(counts) == n_joints else (0,) * n_joints,)


def initial(pairs: Sequence[PairGuard], T_meas_C: Sequence[float] = ()) -> tuple[JointState, ...]:
    """Each pair's rule state as a run starts: a wire still above its hand-over threshold (left
    hot by the run before) is the active one, so its antagonist waits for it to cool, as at a
    switch mid-run (the hotter, if both are); none hot (or no reading): none active yet."""
    return tuple(_left_hot(p, T_meas_C) for p in pairs)


def _left_hot(pair: PairGuard, T_meas_C: Sequence[float]) -> JointState:
    if len(T_meas_C) <= max(pair.wires):
        return JointState()
    T = [float(T_meas_C[w]) for w in pair.wires]
    hot = [side for side in (0, 1) if T[side] >= pair.thresholds_C[side]]  # NaN: not hot
    if not hot:
        return JointState()
    side: Side = 0 if hot == [0] or (len(hot) == 2 and T[0] >= T[1]) else 1
    return JointState(active=side)


def guard(
    pairs: Sequence[PairGuard],
    states: Sequence[JointState],
    widths_ms: Sequence[float],
    T_meas_C: Sequence[float],
) -> Guarded:
    """The widths the loop may lay this period, and each pair's rule state after it."""
    out = [float(w) for w in widths_ms]
    new_states: list[JointState] = []
    waiting: list[bool] = []
    both: list[bool] = []
    for pair, state in zip(pairs, states, strict=True):
        a, b = pair.wires
        asked = [side for side, w in ((0, a), (1, b)) if out[w] > 0.0]
        both.append(len(asked) == 2)
        if not asked:
            new_states.append(state)
            waiting.append(False)
            continue
        requested: Side = 0 if asked[0] == 0 else 1
        if len(asked) == 2 and state.active is not None:
            requested = state.active
        st = joint_step(state, requested, (float(T_meas_C[a]), float(T_meas_C[b])), pair.thresholds_C)
        heated = heated_side(st)
        for side, w in ((0, a), (1, b)):
            if side != heated:
                out[w] = 0.0
        new_states.append(st)
        waiting.append(st.waiting_for is not None)
    return Guarded(out, tuple(new_states), tuple(waiting), tuple(both))
