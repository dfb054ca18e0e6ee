"""The thermal identification's plan: `default_plan` chooses the widths (x spanning both
exponentials of Eq. 12) and `segment_switch` lays out one segment's switch pattern.
Pure: no I/O, no clocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smalab.sim import thermal
from smalab.sim.params import ThermalParams


@dataclass(frozen=True)
class PlanSegment:
    pulse_width_ms: float
    x_A2: float  # (width / period) I^2
    predicted_rise_C: float  # by the prior model (Eqs. 11/12)


def default_plan(
    current_A: float = 2.0,
    period_ms: float = 200.0,
    *,
    tick_ms: float = 2.0,
    ambient_C: float = 22.0,
    max_temp_C: float = 80.0,
    low_x_A2: tuple[float, ...] = (0.04, 0.12, 0.24, 0.4, 0.6, 0.85),
    n_high: int = 5,
    prior: ThermalParams | None = None,
) -> list[PlanSegment]:
    """Open-loop segments spanning x so that both exponentials of Eq. 12 are identifiable.

    The fast term exp(-k1 x) (k1 ~ 5.4 /A^2) lives below 1 A^2, so `low_x_A2` puts six
    points there; `n_high` points then run linearly from 1.2 A^2 up to the largest x
    whose steady temperature by the prior model stays <= max_temp_C at ambient_C.
    Widths are whole ticks; duplicates after rounding are dropped.
    """
    if not (current_A > 0 and period_ms > 0 and 0 < tick_ms <= period_ms):
        raise ValueError("current_A, period_ms must be > 0 and tick_ms in (0, period_ms]")
    th = prior or ThermalParams()
    i2 = current_A**2
    x_top = float(thermal.power_for_rise(max_temp_C - ambient_C, th, i2))
    targets = [v for v in low_x_A2 if v < x_top]
    lo_high = min(1.2, x_top)
    if n_high > 0 and x_top > lo_high:
        targets += list(np.linspace(lo_high, x_top, n_high))
    out: list[PlanSegment] = []
    seen: set[int] = set()
    for xt in targets:
        ticks = (
            math.floor(period_ms * xt / i2 / tick_ms + 1e-9)
            if xt == x_top
            else round(period_ms * xt / i2 / tick_ms)
        )
        ticks = int(min(max(ticks, 1), period_ms / tick_ms))
        if ticks in seen:
            continue
        seen.add(ticks)
        w = ticks * tick_ms
        x = w / period_ms * i2
        out.append(PlanSegment(w, x, float(thermal.steady_rise(x, th))))
    return out


@dataclass(frozen=True)
class SegmentPattern:
    """The switch states of one segment, one per tick (tick i covers [i dt, (i + 1) dt))."""

    switch: NDArray[np.bool_]  # shape (n_ticks,)
    tick_s: float
    t_on_s: float  # relative to the segment's start
    t_off_s: float
    pulse_width_ms: float
    period_ms: float
    x_A2: float


def segment_switch(
    pulse_width_ms: float,
    period_ms: float,
    current_A: float,
    idle_s: float,
    hold_s: float,
    cool_s: float,
    tick_s: float = 0.002,
) -> SegmentPattern:
    """The switch pattern of one segment: off idle_s, PWM (pulse at each period's start) hold_s, off cool_s.

    hold_s is rounded to whole periods, so the mean power over the hold is exactly x.
    """
    per = round(period_ms * 1e-3 / tick_s)
    wid = round(pulse_width_ms * 1e-3 / tick_s)
    if not (per > 0 and 0 <= wid <= per):
        raise ValueError("pulse width must be in [0, period] and the period at least one tick")
    n_idle = round(idle_s / tick_s)
    n_per = max(1, round(hold_s / (per * tick_s)))
    n_cool = round(cool_s / tick_s)
    one = np.zeros(per, dtype=np.bool_)
    one[:wid] = True
    sw = np.concatenate([np.zeros(n_idle, np.bool_), np.tile(one, n_per), np.zeros(n_cool, np.bool_)])
    return SegmentPattern(
        switch=sw,
        tick_s=tick_s,
        t_on_s=n_idle * tick_s,
        t_off_s=(n_idle + n_per * per) * tick_s,
        pulse_width_ms=wid * tick_s * 1e3,
        period_ms=per * tick_s * 1e3,
        x_A2=wid / per * current_A**2,
    )
