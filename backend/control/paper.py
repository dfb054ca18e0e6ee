"""The paper's PWM nonlinear PID with feed-forward: Eq. 9 and the rules of section 3.2.

    dt = Kp e + KD de + KI(T_d) int(e) + KT (e^2 + e^3) + dt_h          (Eq. 9)

Units (the paper states none; this reading reproduces its figures, SPEC.md):
  dt, dt_h      ms, decided once per PWM period P
  e             °C, T_d - T_measured
  de            °C/ms: the change of e over one period divided by P in ms
  int(e)        °C·ms: e * P accumulated once per period
  Kp  ms/°C, KD ms^2/°C, KI = ki_coeff * T_d in 1/(°C·...)·ms -> ms, KT ms/°C^2 and ms/°C^3
Rules (section 3.2):
  1. the integral is off until |T - T_d(first)| <= 1 °C (then stays on);
  2./3. dt is clamped to [dt_h, dt_h + 20 ms];
  4. dt = dt_h while e > 2 °C;
  5. dt = 0.2 dt_h while e < 0.
Beyond the paper (it is silent): the integral's contribution is clamped to the
+-20 ms band of rule 3 (anti-windup), and the width is finally held in [0, P].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from smalab.backend.control.feedforward import Eq13, eq13_width_ms

EQ13_PAPER = Eq13()


@dataclass(frozen=True)
class PaperGains:
    """The paper's gains (section 3.2) and rule constants; the preset `paper`."""

    kp: float = 55.0  # ms/°C
    kd: float = 45_000.0  # ms per (°C/ms)
    ki_coeff: float = 0.0001  # KI = ki_coeff * T_d, ms per (°C·ms)
    kt: float = 700.0  # ms/°C^2 (and ms/°C^3)
    band_ms: float = 20.0  # rule 3: dt_max = dt_min + band
    boost_C: float = 2.0  # rule 4: feed-forward only while e > boost
    overshoot_factor: float = 0.2  # rule 5: dt = factor * dt_h while e < 0
    integral_enable_C: float = 1.0  # rule 1

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise ValueError(f"gain {name} must be finite, got {value}")
        if self.band_ms < 0 or self.boost_C < 0 or self.integral_enable_C < 0:
            raise ValueError("band_ms, boost_C and integral_enable_C must be >= 0")
        if not 0.0 <= self.overshoot_factor <= 1.0:
            raise ValueError(f"overshoot_factor must be in [0, 1], got {self.overshoot_factor}")


@dataclass(frozen=True)
class PaperState:
    integral_Cms: float = 0.0  # int(e), °C·ms
    e_prev_C: float | None = None
    integral_on: bool = False  # rule 1 latch


@dataclass(frozen=True)
class PaperTerms:
    """The pieces of one decision, for telemetry and tests."""

    width_ms: float
    ff_ms: float
    p_ms: float
    d_ms: float
    i_ms: float
    t_ms: float
    rule: str  # "pid", "boost" (rule 4), "overshoot" (rule 5), "clamp_min", "clamp_max"


def paper_step(
    state: PaperState,
    gains: PaperGains,
    *,
    T_d_C: float,
    T_meas_C: float,
    T_first_C: float,
    ambient_C: float,
    current_A: float,
    period_ms: float,
    line: Eq13 = EQ13_PAPER,
) -> tuple[PaperState, PaperTerms]:
    """One PWM period's decision."""
    e = T_d_C - T_meas_C
    de = 0.0 if state.e_prev_C is None else (e - state.e_prev_C) / period_ms
    integral_on = state.integral_on or abs(T_meas_C - T_first_C) <= gains.integral_enable_C
    integral = state.integral_Cms + e * period_ms if integral_on else state.integral_Cms

    ff = eq13_width_ms(T_d_C, ambient_C, current_A, period_ms, line)
    ki = gains.ki_coeff * T_d_C
    i_term = ki * integral
    # Anti-windup: hold the integral where its term stays inside the band.
    if ki > 0 and abs(i_term) > gains.band_ms:
        i_term = math.copysign(gains.band_ms, i_term)
        integral = i_term / ki
    p_term = gains.kp * e
    d_term = gains.kd * de
    t_term = gains.kt * (e * e + e * e * e)
    width = p_term + d_term + i_term + t_term + ff  # Eq. 9

    rule = "pid"
    if width < ff:
        width, rule = ff, "clamp_min"  # rule 2
    elif width > ff + gains.band_ms:
        width, rule = ff + gains.band_ms, "clamp_max"  # rule 3
    if e > gains.boost_C:
        width, rule = ff, "boost"  # rule 4
    elif e < 0.0:
        width, rule = gains.overshoot_factor * ff, "overshoot"  # rule 5
    width = min(max(width, 0.0), period_ms)

    new_state = replace(state, integral_Cms=integral, e_prev_C=e, integral_on=integral_on)
    return new_state, PaperTerms(width, ff, p_term, d_term, i_term, t_term, rule)
