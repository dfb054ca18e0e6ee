"""The joint's quasi-static moves the planner runs: a wire heated toward an angle, where a
wire starts to move the joint, the joint's reach, and what the planner knows of the plant.

Each step is `sim.joint_model.equilibrium` from the last state, so the wires'
transformation history (sim/hysteresis.py) is carried along as the plan
would drive it. Temperatures °C, angles deg, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from smalab.sim import joint_model, thermal
from smalab.sim.joint_model import JointParams, JointState
from smalab.sim.params import ThermalParams


@dataclass(frozen=True)
class PlantLimits:
    """What the planner knows of the thermal plant and the supply."""

    ambient_C: float = 22.0
    current_A: float = 2.0
    duty_max: float = 0.9
    thermal: ThermalParams = field(default_factory=ThermalParams)

    @property
    def hottest_C(self) -> float:
        """The steady temperature at the widest duty (Eq. 11), °C."""
        return self.ambient_C + float(thermal.steady_rise(self.duty_max * self.current_A**2, self.thermal))

    def cooling_time_s(self, T_C: float, below_C: float) -> float:
        """Passive cooling (Eq. 8, no input) from T to `below_C`, s (inf if never)."""
        if T_C <= below_C:
            return 0.0
        if below_C <= self.ambient_C:
            return math.inf
        return math.log((T_C - self.ambient_C) / (below_C - self.ambient_C)) / self.thermal.a2_per_s

    def cooled(self, T_C: float, dt_s: float) -> float:
        return self.ambient_C + (T_C - self.ambient_C) * math.exp(-self.thermal.a2_per_s * dt_s)


def wire_T(side: int, T_active: float, T_other: float) -> tuple[float, float]:
    return (T_active, T_other) if side == 0 else (T_other, T_active)


def reached(angle_deg: float, target_deg: float, side: int, tol: float) -> bool:
    return angle_deg >= target_deg - tol if side == 0 else angle_deg <= target_deg + tol


def march(
    state: JointState,
    side: int,
    T_act: float,
    T_other: float,
    target_deg: float,
    T_top: float,
    p: JointParams,
    tol_deg: float,
    step_C: float,
) -> tuple[JointState, float]:
    """Heat the active wire from T_act toward the temperature that brings the joint to target (<= T_top)."""
    st = joint_model.equilibrium(state, *wire_T(side, T_act, T_other), p)
    T = T_act
    while not reached(st.angle_deg, target_deg, side, tol_deg) and T < T_top - 1e-12:
        Tn = min(T + step_C, T_top)
        sn = joint_model.equilibrium(st, *wire_T(side, Tn, T_other), p)
        if reached(sn.angle_deg, target_deg, side, 0.0):
            span = sn.angle_deg - st.angle_deg
            Ti = T + (Tn - T) * ((target_deg - st.angle_deg) / span if span != 0.0 else 1.0)
            return joint_model.equilibrium(st, *wire_T(side, Ti, T_other), p), Ti
        st, T = sn, Tn
    return st, T


def move_threshold_C(state: JointState, side: int, T_from: float, T_other: float, p: JointParams) -> float:
    """The temperature at which wire `side`, heated from T_from, starts to move the joint (0.05°)."""
    st = joint_model.equilibrium(state, *wire_T(side, T_from, T_other), p)
    start, T = st.angle_deg, T_from
    while T < 150.0:
        T += 0.25
        st = joint_model.equilibrium(st, *wire_T(side, T, T_other), p)
        if abs(st.angle_deg - start) > 0.05:
            return T
    return math.inf


@lru_cache(maxsize=32)
def reach_deg(p: JointParams, T_top_C: float, ambient_C: float) -> tuple[float, float]:
    """The joint's reach: each wire heated to T_top against the other at ambient (from assembly), deg."""
    out = []
    for side in (0, 1):
        st = joint_model.assembled(p)
        for T in np.arange(ambient_C, T_top_C + 1e-9, 0.5):
            st = joint_model.equilibrium(st, *wire_T(side, float(T), ambient_C), p)
        out.append(st.angle_deg)
    return out[1], out[0]
