"""The state a joint run starts in, as the planner models it.

A queued joint run starts where the run before it left the joint: a wire still
hot, the joint bent (a one-way wire keeps its shape on cooling, docs/joints.md).
The planner models a wire's transformation history (sim/hysteresis.py) only from
a known state, and the one state a reading fixes is the cold one: both wires
below their hand-over threshold (M_f, or the early switch's) are taken as
martensite, stress-free at the measured angle, each detwinned as far as its
strain there (Eq. 1 with the mount). So a plan from a measured start first lets
every wire above its threshold cool (Eq. 8, no input; the trajectory's clock
held, as in the start-up preheat), then plans from the joint at rest at that angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smalab.sim import hysteresis
from smalab.sim.joint_model import JointParams, JointState


@dataclass(frozen=True)
class JointStart:
    """A joint's measured start: each wire's temperature (a, b), °C, and the joint's angle, deg."""

    T_C: tuple[float, float]
    angle_deg: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (*self.T_C, self.angle_deg)):
            raise ValueError(f"a joint's start state must be finite, got {self}")


def at_rest(p: JointParams, angle_deg: float) -> JointState:
    """Both wires cold martensite, stress-free, at `angle_deg` (the joint's state at rest there)."""
    phi = math.radians(angle_deg)
    eps_a, eps_b = p.strains(phi)
    return JointState(
        wire_a=hysteresis.assembled(eps_a, p.wire_a),
        wire_b=hysteresis.assembled(eps_b, p.wire_b),
        angle_rad=phi,
    )
