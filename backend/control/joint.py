"""An antagonistic joint: two wires, one heated at a time.

The paper (section 1) switches to the other wire only once the heated one has
cooled back to martensite, so that the hysteresis never needs modelling and
the heated wire never fights a hot partner. `joint_step` is that rule: asked
for the other side, the joint turns both wires off and waits until the hot
wire's reading is below its M_f before it hands the heating over.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Side = Literal[0, 1]


@dataclass(frozen=True)
class JointState:
    active: Side | None = None  # the wire the controller may heat
    waiting_for: Side | None = None  # requested side, held until the other cools


def joint_step(
    state: JointState, requested: Side, T_meas_C: tuple[float, float], M_f_C: tuple[float, float]
) -> JointState:
    """Which wire may be heated this period, given the side that is asked for."""
    if state.active is None or state.active == requested:
        return JointState(active=requested, waiting_for=None)
    hot = state.active
    if T_meas_C[hot] < M_f_C[hot]:
        return JointState(active=requested, waiting_for=None)
    return JointState(active=hot, waiting_for=requested)


def heated_side(state: JointState) -> Side | None:
    """The wire that gets its width this period; None while the joint waits to cool."""
    return None if state.waiting_for is not None else state.active
