"""A joint's plan and what goes into it: the planner's options, the plan (each wire's
temperature program, its switches and waits, the predicted angle) and the refusal of a
trajectory the joint cannot follow, with its nearest feasible version. The planner that makes
them: `backend/planning/planner.py`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.joint import SwitchRule
from smalab.backend.planning.start_state import JointStart

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerOptions:
    rule: SwitchRule = field(default_factory=SwitchRule)
    max_rate_C_per_s: float = 1.6  # quasi-static heating (section 3.2)
    max_temperature_C: float = 80.0  # the planner's ceiling, °C (the rig trips at 90)
    dt_s: float = 0.2  # plan resolution: one PWM period, s
    tol_deg: float = 0.05  # reference changes smaller than this are holds
    march_C: float = 0.1  # temperature step of the quasi-static march, °C
    preheat_margin_C: float = 3.0  # preheat the antagonist to this much below where it moves the joint
    lookahead_margin_s: float = 2.0  # start a reversal's cooling this much earlier than the estimate, s
    stretch: bool = False  # plan the time-stretched version instead of refusing
    # The start-up preheat's rate, °C/s (None: max_rate_C_per_s). The planner's own choice, not the
    # trajectory's: period_fit.plan_joints lowers it where several joints preheat at once and their
    # widths would not fit one period (they share it).
    startup_rate_C_per_s: float | None = None
    # The start-up preheat's margin below where the wire moves the joint, °C (None: preheat_margin_C);
    # the clock is held meanwhile, so a slower-climbing plan preheats closer (period_fit.py).
    startup_margin_C: float | None = None

    @property
    def startup_rate(self) -> float:
        return self.max_rate_C_per_s if self.startup_rate_C_per_s is None else self.startup_rate_C_per_s


@dataclass(frozen=True)
class Switch:
    t_s: float
    to_wire: int


@dataclass(frozen=True)
class Wait:
    start_s: float
    end_s: float
    reason: str
    wires: tuple[int, ...] = ()  # the wire(s) of the pair (0 = a, 1 = b) the wait is for


@dataclass(frozen=True)
class JointPlan:
    joint: int
    t_s: Array  # plan times, s (one per dt_s)
    clock_s: Array  # the trajectory's own time at each plan time (behind t_s where stretched)
    angle_ref_deg: Array
    angle_plan_deg: Array  # what the model predicts the joint does under this plan
    T_ref_C: Array  # (n, 2): each wire's temperature program, NaN where it is off
    switches: tuple[Switch, ...]
    waits: tuple[Wait, ...]
    min_switches: int
    stretched_s: float
    warnings: tuple[str, ...]
    peak_stress_MPa: tuple[float, float] = (0.0, 0.0)  # each wire's highest outer-fibre stress in the plan
    start: JointStart | None = None  # the measured state it was planned from (None: cold at 0°)

    @property
    def execution_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0

    @property
    def peak_C(self) -> tuple[float, float]:
        T = np.nan_to_num(self.T_ref_C, nan=-math.inf)
        return float(T[:, 0].max()), float(T[:, 1].max())


class PlanRefused(ValueError):
    """A trajectory the joint cannot follow: the time, the reason, and the nearest feasible version."""

    def __init__(
        self,
        message: str,
        t_s: float,
        nearest: JointPlan | None,
        nearest_plans: tuple[JointPlan, ...] | None = None,
    ) -> None:
        super().__init__(message)
        self.t_s = t_s
        self.nearest = nearest
        # Where the nearest version is every joint's plan (the period fit): all of them.
        self.nearest_plans = (
            nearest_plans if nearest_plans is not None else ((nearest,) if nearest is not None else None)
        )
