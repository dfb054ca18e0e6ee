"""The thermal model of section 3.1: Eqs. 8, 11, 12.

x = (dt/P) I^2 is the PWM power parameter in A^2 (duty times current squared).
The steady rise above ambient is dT_ss = (a1(x) / a2) R x (Eq. 11 with Eq. 12),
reached in a first-order step response with time constant 1/a2.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smalab.sim.params import ThermalParams

Array = NDArray[np.float64]


def a1(x_A2: ArrayLike, th: ThermalParams) -> Array:
    """Eq. 12: a1(x) = 7.99 exp(-5.417 x) + 3.413 exp(-0.112 x), in °C/J."""
    x = np.asarray(x_A2, dtype=np.float64)
    return np.asarray(th.a1_c1 * np.exp(-th.a1_k1_per_A2 * x) + th.a1_c2 * np.exp(-th.a1_k2_per_A2 * x))


def steady_rise(x_A2: ArrayLike, th: ThermalParams) -> Array:
    """Eqs. 11/12: the steady temperature rise (°C) for power parameter x (A^2)."""
    x = np.asarray(x_A2, dtype=np.float64)
    return np.asarray(a1(x, th) / th.a2_per_s * th.R_ohm * x)


def power_for_rise(rise_C: ArrayLike, th: ThermalParams, x_max_A2: float) -> Array:
    """Eqs. 11/12 inverted: the x (A^2) whose steady rise is rise_C, in [0, x_max].

    a1(x) x increases with x for x < 1/k2 (about 8.9 A^2), so bisection is safe.
    """
    r = np.asarray(rise_C, dtype=np.float64)
    lo = np.zeros(r.shape)
    hi = np.full(r.shape, float(x_max_A2))
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        below = steady_rise(mid, th) < r
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.asarray(0.5 * (lo + hi))


@lru_cache(maxsize=256)
def rise_table(th: ThermalParams, x_max_A2: float) -> tuple[Array, Array]:
    """(x, steady rise) on 4097 points of [0, x_max]: what power_for_rise_fast interpolates."""
    x = np.linspace(0.0, x_max_A2, 4097)
    return x, steady_rise(x, th)


def power_for_rise_fast(rise_C: float, th: ThermalParams, x_max_A2: float) -> float:
    """power_for_rise for one value, by interpolating a table (error < 1e-4 A^2)."""
    x, rise = rise_table(th, x_max_A2)
    return float(np.interp(rise_C, rise, x))
