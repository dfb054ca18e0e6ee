"""Laying several wires' on-windows one after another in one PWM period.

Several wires share one current supply, so at most one conducts at a time:
wire 0 is on for its width from the start of the period, wire 1 from where
wire 0 ended, and so on (section 2.5). Widths resolve to whole ticks (2 ms
at 500 Hz). If the widths add up to more than the period, each is scaled
down in proportion so that all of them fit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def period_ticks(period_ms: float, tick_s: float) -> int:
    """The PWM period in whole loop ticks (raises ValueError if it is not whole)."""
    ticks = period_ms / (tick_s * 1000.0)
    if abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
        raise ValueError(f"period {period_ms} ms is not a whole number of {tick_s * 1000:g} ms ticks")
    return round(ticks)


def width_ticks(widths_ms: list[float], period_ticks: int, tick_ms: float) -> list[int]:
    """Each width rounded to whole ticks, scaled down together to fit the period."""
    ticks = [max(0, round(w / tick_ms)) for w in widths_ms]
    total = sum(ticks)
    if total > period_ticks:
        ticks = [int(t * period_ticks // total) for t in ticks]
    return ticks


def lay_windows(widths_ms: list[float], period_ticks: int, tick_ms: float) -> NDArray[np.bool_]:
    """The switch states (period_ticks, n_wires) for one period."""
    ticks = width_ticks(widths_ms, period_ticks, tick_ms)
    switch = np.zeros((period_ticks, len(widths_ms)), dtype=np.bool_)
    start = 0
    for w, n in enumerate(ticks):
        switch[start : start + n, w] = True
        start += n
    return switch
