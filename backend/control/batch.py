"""The two controllers' decisions, one scalar at a time, compiled for the batch simulator.

The same arithmetic as `paper.paper_step` (Eq. 9 and the rules of section
3.2) and `model.model_step` (the observer and Eqs. 11/12 inverted), in the
same order of operations, so that a batch run of one equals the headless
run to rounding. State and gains travel as flat float arrays; the `PS_*`,
`PG_*`, `MS_*` and `MG_*` constants name their slots, and `paper_gains_vector`
/ `model_gains_vector` fill the gains from the dataclasses. Pure.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.sim.kernel_jit import kernel_jit

Array = NDArray[np.float64]

# Paper gains (PaperGains, in field order).
PG_KP, PG_KD, PG_KI, PG_KT, PG_BAND, PG_BOOST, PG_OVERSHOOT, PG_ENABLE = range(8)
PG_SLOTS = 8
# Paper state.
PS_INTEGRAL, PS_E_PREV, PS_HAS_PREV, PS_INTEGRAL_ON = range(4)
PS_SLOTS = 4
# Model gains (ModelGains, in field order).
MG_LEAD, MG_KI, MG_INT_MAX, MG_INT_ENABLE, MG_MAX_RATE, MG_OBSERVER = range(6)
MG_KICK, MG_KICK_WINDOW, MG_KICK_MAX_STEP = 6, 7, 8
MG_SLOTS = 9
# Model state.
MS_T_HAT, MS_M_HAT, MS_STARTED, MS_X_PREV, MS_INTEGRAL = range(5)
MS_SLOTS = 5
# What the controller knows of the plant (PlantKnowledge), per run.
K_AMBIENT, K_CURRENT, K_I2, K_PERIOD_MS, K_LAG_S, K_A2, K_R, K_C1, K_K1, K_C2, K_K2, K_SLOPE, K_INTERCEPT = (
    range(13)
)
K_SLOTS = 13


def paper_gains_vector(g: PaperGains) -> Array:
    return np.array(
        [g.kp, g.kd, g.ki_coeff, g.kt, g.band_ms, g.boost_C, g.overshoot_factor, g.integral_enable_C]
    )


def model_gains_vector(g: ModelGains) -> Array:
    return np.array(
        [
            g.lead_s,
            g.ki_per_s,
            g.integral_max_C,
            g.integral_enable_C,
            g.max_rate_C_per_s,
            g.observer_gain,
            g.kick_gain,
            g.kick_window_s,
            g.kick_max_step_C,
        ]
    )


def _jit(fn: Any) -> Any:
    return kernel_jit(fn)


@_jit
def width_for_power(x: float, I2: float, period_ms: float) -> float:
    """feedforward.width_for_power: dt = P x / I^2 (ms), clamped to [0, P]."""
    return min(max(period_ms * x / I2, 0.0), period_ms)


@_jit
def paper_decide(s: Array, g: Array, k: Array, T_d: float, T_meas: float, T_first: float) -> float:
    """paper.paper_step: Eq. 9 with rules 1-5; updates the state s in place, returns the width (ms)."""
    P = k[K_PERIOD_MS]
    e = T_d - T_meas
    de = 0.0 if s[PS_HAS_PREV] == 0.0 else (e - s[PS_E_PREV]) / P
    integral_on = s[PS_INTEGRAL_ON] != 0.0 or abs(T_meas - T_first) <= g[PG_ENABLE]
    integral = s[PS_INTEGRAL] + e * P if integral_on else s[PS_INTEGRAL]
    # Eq. 13, the feed-forward.
    x_ff = k[K_SLOPE] * (T_d - k[K_AMBIENT]) + k[K_INTERCEPT]
    ff = width_for_power(x_ff, k[K_I2], P)
    ki = g[PG_KI] * T_d
    i_term = ki * integral
    if ki > 0 and abs(i_term) > g[PG_BAND]:
        i_term = np.copysign(g[PG_BAND], i_term)
        integral = i_term / ki
    p_term = g[PG_KP] * e
    d_term = g[PG_KD] * de
    t_term = g[PG_KT] * (e * e + e * e * e)
    width = p_term + d_term + i_term + t_term + ff  # Eq. 9
    if width < ff:
        width = ff  # rule 2
    elif width > ff + g[PG_BAND]:
        width = ff + g[PG_BAND]  # rule 3
    if e > g[PG_BOOST]:
        width = ff  # rule 4
    elif e < 0.0:
        width = g[PG_OVERSHOOT] * ff  # rule 5
    width = min(max(width, 0.0), P)
    s[PS_INTEGRAL] = integral
    s[PS_E_PREV] = e
    s[PS_HAS_PREV] = 1.0
    s[PS_INTEGRAL_ON] = 1.0 if integral_on else 0.0
    return float(width)


@_jit
def _steady_rise(x: float, k: Array) -> float:
    """thermal.steady_rise with the controller's Eq. 12."""
    a1 = k[K_C1] * np.exp(-k[K_K1] * x) + k[K_C2] * np.exp(-k[K_K2] * x)
    return float(a1 / k[K_A2] * k[K_R] * x)


@_jit
def model_decide(
    s: Array,
    g: Array,
    k: Array,
    rise_x: Array,
    rise_C: Array,
    T_meas: float,
    T_d_now: float,
    T_d_ahead: float,
    T_d_before: float,
) -> float:
    """model.model_step: observer, aim, Eqs. 11/12 inverted; updates s in place, returns the width (ms)."""
    P_s = k[K_PERIOD_MS] / 1000.0
    amb = k[K_AMBIENT]
    a2 = k[K_A2]
    lag = k[K_LAG_S]
    if s[MS_STARTED] == 0.0:
        T_hat = T_meas
        m_hat = T_meas
    else:
        T_prev = s[MS_T_HAT]
        decay = np.exp(-a2 * P_s)
        T_hat = amb + (T_prev - amb) * decay + _steady_rise(s[MS_X_PREV], k) * (1.0 - decay)  # Eq. 11
        if lag > 0:
            gl = np.exp(-P_s / lag)
            slope_lag = (T_hat - T_prev) * (lag / P_s) * (1.0 - gl)
            m_hat = T_hat - slope_lag + (s[MS_M_HAT] - T_prev) * gl
        else:
            m_hat = T_hat
        innovation = T_meas - m_hat
        T_hat += g[MG_OBSERVER] * innovation
        m_hat += g[MG_OBSERVER] * innovation
    e = T_d_now - T_meas
    integral = s[MS_INTEGRAL]
    if abs(e) <= g[MG_INT_ENABLE]:
        integral += g[MG_KI] * e * P_s
        integral = max(-g[MG_INT_MAX], min(g[MG_INT_MAX], integral))
    step = T_d_ahead - T_d_before
    kick = g[MG_KICK] * step if abs(step) <= g[MG_KICK_MAX_STEP] else 0.0
    aim = T_d_ahead + kick + integral
    aim = min(aim, T_hat + g[MG_MAX_RATE] * P_s)
    decay = np.exp(-a2 * P_s)
    rise_ss = ((aim - amb) - (T_hat - amb) * decay) / (1.0 - decay)
    x = 0.0 if rise_ss <= 0 else float(np.interp(rise_ss, rise_C, rise_x))
    width = width_for_power(x, k[K_I2], k[K_PERIOD_MS])
    s[MS_T_HAT] = T_hat
    s[MS_M_HAT] = m_hat
    s[MS_STARTED] = 1.0
    s[MS_X_PREV] = x
    s[MS_INTEGRAL] = integral
    return float(width)
