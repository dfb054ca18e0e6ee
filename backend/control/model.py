"""The `model` controller: a plant-model feed-forward that beats the paper's NPID.

Each PWM period it
  1. estimates the wire's true temperature with an observer of the first-order
     plant (Eqs. 11/12) and of the RTD's lag, corrected by the reading;
  2. aims the true temperature one period ahead at the reference `lead_s`
     later (so that the lagged reading meets the reference on time), limited
     to the quasi-static heating rate; a small step of the reference (a 2 s
     sample of a polynomial, at most `kick_max_step_C`) is aimed past by
     `kick_gain` times its size for `kick_window_s`: the RTD lags the wire, so
     the wire must run ahead of the step for the reading to meet it on time
     (the best plan, benchmarks.tracking_floor, heats at full power through a
     sample's edge and lets the wire fall back after it);
  3. inverts the plant for that: the constant heating rate u (°C/s) that
     takes T to the aim in one period, and the power x with a1(x) R x = u
     (Eqs. 11/12 inverted) -- this is the feed-forward of the reference's rate
     and the plant's time constant 1/a2;
  4. adds a slow integral of the measured error to the aim (°C), which
     absorbs what the model gets wrong, clamped to +-integral_max_C.
Temperatures °C, times s, widths ms, x in A^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from smalab.backend.control.feedforward import width_for_power
from smalab.sim import thermal
from smalab.sim.params import ThermalParams


@dataclass(frozen=True)
class ModelGains:
    # Defaults from a sweep on the batch simulator (docs/tuning.md, "A controller at the floor").
    lead_s: float = 0.3  # aim this far ahead of the reference, s (about the RTD lag)
    ki_per_s: float = 0.25  # integral gain on the measured error, 1/s
    integral_max_C: float = 2.0  # anti-windup clamp of the integral's aim offset, °C
    integral_enable_C: float = 1.0  # integral only while |e| <= this, °C
    max_rate_C_per_s: float = 1.6  # quasi-static heating limit, °C/s
    observer_gain: float = 0.2  # share of the reading's innovation taken per period
    kick_gain: float = 0.1  # aim past a small step by this share of it, for kick_window_s
    kick_window_s: float = 0.42  # how long after the aim reaches a small step it aims past it, s
    kick_max_step_C: float = 1.5  # steps of the reference up to this size are kicked, °C

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"model gain {name} must be finite and >= 0, got {value}")
        if self.observer_gain > 1:
            raise ValueError(f"observer_gain must be in [0, 1], got {self.observer_gain}")


@dataclass(frozen=True)
class ModelState:
    T_hat_C: float | None = None  # estimated true temperature
    m_hat_C: float | None = None  # estimated RTD element temperature
    x_prev_A2: float = 0.0  # power applied in the last period
    integral_C: float = 0.0  # aim offset from the integral, °C


@dataclass(frozen=True)
class ModelTerms:
    width_ms: float
    aim_C: float
    T_hat_C: float
    integral_C: float


def _predict(T: float, x: float, ambient: float, P_s: float, th: ThermalParams) -> float:
    """Eq. 11 over one period from T with constant power x."""
    decay = math.exp(-th.a2_per_s * P_s)
    return ambient + (T - ambient) * decay + float(thermal.steady_rise(x, th)) * (1.0 - decay)


def model_step(
    state: ModelState,
    gains: ModelGains,
    *,
    T_meas_C: float,
    T_d_now_C: float,
    T_d_ahead_C: float,
    T_d_before_C: float,
    ambient_C: float,
    current_A: float,
    period_ms: float,
    sensor_lag_s: float,
    th: ThermalParams,
) -> tuple[ModelState, ModelTerms]:
    """One PWM period's decision. T_d_ahead_C is the reference at now + P + lead_s,
    T_d_before_C the reference kick_window_s before that."""
    P_s = period_ms / 1000.0
    # 1. Observer: predict the last period, then correct by the innovation.
    if state.T_hat_C is None or state.m_hat_C is None:
        T_hat, m_hat = T_meas_C, T_meas_C
    else:
        T_prev = state.T_hat_C
        T_hat = _predict(T_prev, state.x_prev_A2, ambient_C, P_s, th)
        if sensor_lag_s > 0:
            g = math.exp(-P_s / sensor_lag_s)
            slope_lag = (T_hat - T_prev) * (sensor_lag_s / P_s) * (1.0 - g)
            m_hat = T_hat - slope_lag + (state.m_hat_C - T_prev) * g
        else:
            m_hat = T_hat
        innovation = T_meas_C - m_hat
        T_hat += gains.observer_gain * innovation
        m_hat += gains.observer_gain * innovation

    # 4. Integral of the measured error, only near the reference.
    e = T_d_now_C - T_meas_C
    integral = state.integral_C
    if abs(e) <= gains.integral_enable_C:
        integral += gains.ki_per_s * e * P_s
        integral = max(-gains.integral_max_C, min(gains.integral_max_C, integral))

    # 2. The aim, past a small step just taken, rate-limited on heating.
    step = T_d_ahead_C - T_d_before_C
    kick = gains.kick_gain * step if abs(step) <= gains.kick_max_step_C else 0.0
    aim = T_d_ahead_C + kick + integral
    aim = min(aim, T_hat + gains.max_rate_C_per_s * P_s)

    # 3. Invert the plant over one period: rise_ss such that _predict(...) = aim.
    decay = math.exp(-th.a2_per_s * P_s)
    rise_ss = ((aim - ambient_C) - (T_hat - ambient_C) * decay) / (1.0 - decay)
    x_max = current_A**2
    x = 0.0 if rise_ss <= 0 else thermal.power_for_rise_fast(rise_ss, th, x_max)
    width = width_for_power(x, current_A, period_ms)

    new_state = replace(state, T_hat_C=T_hat, m_hat_C=m_hat, x_prev_A2=x, integral_C=integral)
    return new_state, ModelTerms(width, aim, T_hat, integral)
