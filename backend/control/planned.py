"""The `planned` controller: follows a heating plan made before the run, with feedback.

The plan (control.heating_plan) is every period's width, optimised at run
creation against an internal model of Eq. 12 with its one-second power window,
and the temperatures that model predicts. Each period this controller
  1. estimates the wire's true temperature with an observer of the same model
     (the widths it applied, a1 of the power averaged over the window, the RTD's
     lag), corrected by `observer_gain` of each reading's innovation;
  2. adds to the planned width the on-time that delivers `feedback_gain` of the
     estimated true error against the plan's (°C of heat this period), and a
     slow integral of the reading's error against the plan's predicted reading
     (an aim offset, °C, as the `model` controller's);
  3. hands over to the `model` controller while the reading is further than
     `capture_band_C` from the plan's (a preheat, a run started from the room,
     a disturbance), and back once within it.
Temperatures °C, times s, widths ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smalab.backend.control.heating_plan import TICK_S, HeatingPlan, a1
from smalab.sim.params import ThermalParams


@dataclass(frozen=True)
class PlannedGains:
    feedback_gain: float = 0.3  # share of the estimated true error corrected per period
    ki_per_s: float = 0.25  # integral gain on the reading's error against the plan, 1/s
    integral_max_C: float = 2.0  # clamp of the integral's aim offset, °C
    observer_gain: float = 0.2  # share of the reading's innovation taken per period
    capture_band_C: float = 1.0  # follow the plan while the reading is this close to it, °C
    # The plan's weight on the wire running ahead of its RTD (the strain figure's error),
    # against the reading's tracking error; used when the plan is made.
    plan_lag_weight: float = 0.0
    # The same, weighed by the model wire's strain slope at the reference: the strain error
    # in units of 1e-3 (control.heating_plan); used when the plan is made. On the one-way wire
    # at 20 ms (5 seeds, docs/tuning.md "Session 6"): 0.16, the 7th-order strain figure 1.48e-4
    # (target 1.5e-4) at 0.0641 °C; 0.04 (the old default): 2.22e-4 at 0.0584 °C.
    plan_strain_weight: float = 0.16

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"planned gain {name} must be finite and >= 0, got {value}")
        if self.observer_gain > 1:
            raise ValueError(f"observer_gain must be in [0, 1], got {self.observer_gain}")


@dataclass
class PlannedState:
    """The observer's estimate and the window of its own past ticks (s, 0..1)."""

    T_hat_C: float
    m_hat_C: float
    window: list[float]  # the last (window - 1) ticks' on-shares, oldest first
    integral_C: float = 0.0
    last_width_ms: float = 0.0
    carry_ms: float = 0.0  # what whole ticks left of the widths asked for so far (error diffusion)


@dataclass(frozen=True)
class PlannedTerms:
    width_ms: float
    plan_width_ms: float
    T_hat_C: float
    plan_T_C: float
    integral_C: float
    following: float  # 1 while following the plan, 0 while the model controller leads


def _advance(
    state: PlannedState, ticks: int, ambient_C: float, current_A: float, th: ThermalParams, lag_s: float
) -> None:
    """The observer's prediction over the last period (in place): the internal model of
    heating_plan with the width this controller applied."""
    I2 = current_A**2
    alpha = math.exp(-th.a2_per_s * TICK_S)
    beta = (1.0 - alpha) / th.a2_per_s
    g = math.exp(-TICK_S / lag_s) if lag_s > 0 else 0.0
    on = state.last_width_ms / (TICK_S * 1000.0)
    win = state.window
    n = len(win) + 1
    total = sum(win)
    T, m = state.T_hat_C - ambient_C, state.m_hat_C - ambient_C
    for i in range(ticks):
        s = min(max(on - i, 0.0), 1.0)
        total += s
        xbar = total * I2 / n
        T = alpha * T + beta * th.R_ohm * I2 * s * float(a1(xbar, th))
        m = g * m + (1.0 - g) * T
        win.append(s)
        total -= win.pop(0)
    state.T_hat_C, state.m_hat_C = T + ambient_C, m + ambient_C


def planned_step(
    state: PlannedState | None,
    gains: PlannedGains,
    plan: HeatingPlan,
    *,
    t_s: float,
    T_meas_C: float,
    model_width_ms: float,
    ambient_C: float,
    current_A: float,
    sensor_lag_s: float,
    th: ThermalParams,
) -> tuple[PlannedState, PlannedTerms]:
    """One period's decision at trajectory time t_s; model_width_ms is what the
    `model` controller decides now (used off the plan)."""
    P_s = plan.period_s
    ticks = max(1, round(P_s / TICK_S))
    if state is None:
        state = PlannedState(T_meas_C, T_meas_C, [float(v) for v in plan.power_hist])
    else:
        _advance(state, ticks, ambient_C, current_A, th, sensor_lag_s)
        innovation = T_meas_C - state.m_hat_C
        state.T_hat_C += gains.observer_gain * innovation
        state.m_hat_C += gains.observer_gain * innovation
    p = plan.at(t_s)
    plan_w = float(plan.width_ms[p])
    following = abs(T_meas_C - float(plan.T_lagged_C[p])) <= gains.capture_band_C
    if following:
        state.integral_C += gains.ki_per_s * (float(plan.T_lagged_C[p]) - T_meas_C) * P_s
        state.integral_C = max(-gains.integral_max_C, min(gains.integral_max_C, state.integral_C))
        e = float(plan.T_true_C[p]) - state.T_hat_C
        heat_C = gains.feedback_gain * e + th.a2_per_s * state.integral_C * P_s  # °C this period
        I2 = current_A**2
        xbar = (sum(state.window) + 1.0) * I2 / (len(state.window) + 1) if state.window else I2
        per_ms = th.R_ohm * I2 * float(a1(xbar, th)) / 1000.0  # °C per ms on
        width = float(np.clip(plan_w + heat_C / per_ms, 0.0, P_s * 1000.0))
    else:
        width = model_width_ms
    # The rig lays whole 2 ms ticks (control.schedule): hand it whole ticks, carrying what each
    # rounding leaves to the next period (a rounding per period would be a bias the plant
    # integrates), and let the observer predict with the width the rig applies.
    tick_ms = TICK_S * 1000.0
    asked = width + state.carry_ms if following else width
    applied = float(np.clip(round(asked / tick_ms) * tick_ms, 0.0, P_s * 1000.0))
    state.carry_ms = asked - applied if following else 0.0
    width = applied
    state.last_width_ms = width
    return state, PlannedTerms(
        width, plan_w, state.T_hat_C, float(plan.T_true_C[p]), state.integral_C, float(following)
    )
