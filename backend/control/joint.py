"""An antagonistic joint: two wires, one heated at a time.

The paper (section 1) switches to the other wire only once the heated one has
cooled back to martensite, so that the hysteresis never needs modelling and
the heated wire never fights a hot partner. `joint_step` is that rule: asked
for the other side, the joint turns both wires off and waits until the hot
wire's reading is below its M_f before it hands the heating over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Side = Literal[0, 1]


@dataclass(frozen=True)
class SwitchRule:
    """When the joint may hand the heating over (docs/joints.md, "Switching early").

    early_C None is the paper's rule: only once the hot wire reads below its
    M_f. A temperature is the option beyond the paper (its stated limitation):
    hand over once the hot wire reads below early_C (°C, never below its M_f:
    that would be later, not earlier), trading a shorter wait against the
    still-stiff antagonist's extra load and the extra energy to overcome it.
    """

    early_C: float | None = None

    def __post_init__(self) -> None:
        if self.early_C is not None and not math.isfinite(self.early_C):
            raise ValueError(f"early_C must be finite, got {self.early_C}")

    def threshold_C(self, M_f_C: float) -> float:
        """The reading below which the hot wire counts as cooled, °C."""
        return M_f_C if self.early_C is None else max(self.early_C, M_f_C)

    def thresholds_C(self, M_f_C: tuple[float, float]) -> tuple[float, float]:
        return self.threshold_C(M_f_C[0]), self.threshold_C(M_f_C[1])


@dataclass(frozen=True)
class JointState:
    active: Side | None = None  # the wire the controller may heat
    waiting_for: Side | None = None  # requested side, held until the other cools


def joint_step(
    state: JointState, requested: Side, T_meas_C: tuple[float, float], M_f_C: tuple[float, float]
) -> JointState:
    """Which wire may be heated this period, given the side that is asked for.

    M_f_C is each wire's hand-over threshold: its M_f for the paper's rule, or
    `SwitchRule.thresholds_C` for the early switch.
    """
    if state.active is None or state.active == requested:
        return JointState(active=requested, waiting_for=None)
    hot = state.active
    if T_meas_C[hot] < M_f_C[hot]:
        return JointState(active=requested, waiting_for=None)
    return JointState(active=hot, waiting_for=requested)


def heated_side(state: JointState) -> Side | None:
    """The wire that gets its width this period; None while the joint waits to cool."""
    return None if state.waiting_for is not None else state.active
