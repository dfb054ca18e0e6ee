"""Feed-forward heating times.

Eq. 13 (the paper's): (dt_h / P) I^2 = 0.05515 dT - 0.16978, dT = T_d - T_amb.
The model feed-forward inverts Eqs. 11/12 instead and adds the rate term.
Widths in ms, temperatures in °C, x = duty * I^2 in A^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smalab.sim import thermal
from smalab.sim.params import ThermalParams


@dataclass(frozen=True)
class Eq13:
    """The paper's linear feed-forward line (Fig. 12, Eq. 13)."""

    slope_A2_per_C: float = 0.05515
    intercept_A2: float = -0.16978

    def power_A2(self, T_d_C: float, ambient_C: float) -> float:
        return self.slope_A2_per_C * (T_d_C - ambient_C) + self.intercept_A2


def width_for_power(x_A2: float, current_A: float, period_ms: float) -> float:
    """dt = P x / I^2 (ms), clamped to [0, P]."""
    return min(max(period_ms * x_A2 / (current_A**2), 0.0), period_ms)


def eq13_width_ms(T_d_C: float, ambient_C: float, current_A: float, period_ms: float, line: Eq13) -> float:
    """dt_h of Eq. 13, in ms, clamped to [0, P]."""
    return width_for_power(line.power_A2(T_d_C, ambient_C), current_A, period_ms)


def model_width_ms(
    T_target_C: float,
    rate_C_per_s: float,
    ambient_C: float,
    current_A: float,
    period_ms: float,
    th: ThermalParams,
) -> float:
    """Inverse of the first-order plant: the steady rise to aim at is
    (T_d - T_amb) + rate / a2, then x from Eqs. 11/12 inverted."""
    rise = (T_target_C - ambient_C) + rate_C_per_s / th.a2_per_s
    if not math.isfinite(rise) or rise <= 0:
        return 0.0
    x_max = current_A**2
    x = thermal.power_for_rise_fast(rise, th, x_max)
    return width_for_power(x, current_A, period_ms)
