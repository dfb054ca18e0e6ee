"""Identification experiments as runs: a thermal plan becomes one open-loop
trajectory (idle, then per pulse width a hold and a cool-down), and a
finished run's table is cut back into its segments and fitted.

Pure: the plan and the fit take arrays and numbers, no instrument, no files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.calibration.constitutive_fit import (
    HeatingData,
    LawComparison,
    compare_laws,
    correct_lag,
)
from smalab.backend.calibration.thermal_fit import ThermalFit, fit_thermal
from smalab.backend.calibration.thermal_plan import default_plan
from smalab.backend.calibration.thermal_segment import SegmentFit, fit_segment
from smalab.sim.params import LoadParams, ThermalParams, WireParams
from smalab.sim.thermal import power_for_rise

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlannedSegment:
    width_ms: float
    x_A2: float  # (width / period) I^2, A^2
    t_on_s: float  # on the trajectory's clock, s
    t_off_s: float
    before_s: float  # the idle or cool-down before t_on, s
    after_s: float  # the cool-down after t_off, s


@dataclass(frozen=True)
class ThermalPlan:
    spec: dict[str, Any]  # an open_loop trajectory (backend.trajectories)
    segments: tuple[PlannedSegment, ...]

    @property
    def duration_s(self) -> float:
        return float(sum(s["duration_s"] for s in self.spec["segments"]))


def thermal_plan(
    *,
    current_A: float,
    period_ms: float,
    tick_ms: float,
    ambient_C: float,
    max_temperature_C: float,
    widths_ms: list[float] | None = None,
    idle_s: float = 10.0,
    hold_s: float = 120.0,
    cool_s: float = 90.0,
    prior: ThermalParams | None = None,
    max_width_ms: float | None = None,
) -> ThermalPlan:
    """The paper's Fig. 11 experiment: pulse widths run open loop, each held hold_s
    (rounded to whole periods) with cool_s of cooling after. Without widths, the
    default plan spans x so that Eq. 12's two exponentials are identifiable and the
    hottest steady state stays 10 °C under the limit (at most 80 °C).

    Widths are whole ticks (x is computed from the width as the loop applies it)
    and at most max_width_ms (the loop's cap under the duty limit); idle and
    cool-down are whole periods, so every switch-on falls on a period start."""
    if widths_ms is None:
        plan = default_plan(
            current_A,
            period_ms,
            tick_ms=tick_ms,
            ambient_C=ambient_C,
            max_temp_C=min(80.0, max_temperature_C - 10.0),
            prior=prior,
        )
        widths_ms = [p.pulse_width_ms for p in plan]
        if max_width_ms is not None:
            widths_ms = sorted({min(w, max_width_ms) for w in widths_ms})
    if not widths_ms:
        raise ValueError("a thermal plan needs at least one pulse width")
    top = period_ms if max_width_ms is None else max_width_ms
    applied = []
    for k, w in enumerate(widths_ms):
        ticks = round(w / tick_ms)
        if not 0 < w <= top or ticks < 1:
            limit = "" if max_width_ms is None else " (the widest the duty limit allows)"
            raise ValueError(f"pulse width {k + 1} ({w:g} ms) must be in (0, {top:g}] ms{limit}")
        applied.append(ticks * tick_ms)
    widths_ms = applied
    periods = period_ms / 1000.0
    hold = max(1, round(hold_s / periods)) * periods
    idle_s = max(1, round(idle_s / periods)) * periods
    cool_s = max(1, round(cool_s / periods)) * periods
    segs: list[dict[str, float]] = [{"width_ms": 0.0, "duration_s": idle_s}]
    planned: list[PlannedSegment] = []
    t = idle_s
    for k, w in enumerate(widths_ms):
        segs += [{"width_ms": float(w), "duration_s": hold}, {"width_ms": 0.0, "duration_s": cool_s}]
        before = idle_s if k == 0 else cool_s
        planned.append(PlannedSegment(float(w), w / period_ms * current_A**2, t, t + hold, before, cool_s))
        t += hold + cool_s
    spec = {"kind": "open_loop", "name": f"thermal identification ({len(planned)} widths)", "segments": segs}
    return ThermalPlan(spec, tuple(planned))


def fresh_readings(t_s: Array, T_C: Array) -> NDArray[np.bool_]:
    """Rows whose reading differs from the row before: new RTD conversions (the
    reading holds between them). A conversion that repeats the value before it
    (0.01 °C resolution, on a plateau) is dropped too: the fit loses a few
    samples, not their timing."""
    keep = np.ones(len(T_C), dtype=np.bool_)
    keep[1:] = np.diff(T_C) != 0
    return keep


@dataclass(frozen=True)
class ThermalResult:
    fit: ThermalFit
    segments: tuple[SegmentFit, ...]
    windows: tuple[tuple[float, float], ...]  # each segment's data window on the trajectory clock, s


def fit_thermal_run(
    t_traj_s: Array,
    T_meas_C: Array,
    plan: tuple[PlannedSegment, ...],
    *,
    R_ohm: float,
    current_A: float,
    period_ms: float,
    tick_s: float,
    configured_ambient_C: float,
    prior: ThermalParams | None = None,
) -> ThermalResult:
    """Cut one wire's run into its planned segments and fit them (section 3.1)."""
    ok = np.isfinite(t_traj_s) & (t_traj_s >= 0) & np.isfinite(T_meas_C)
    fresh = fresh_readings(t_traj_s, T_meas_C) & ok
    t, T = t_traj_s[fresh], T_meas_C[fresh]
    fits: list[SegmentFit] = []
    windows: list[tuple[float, float]] = []
    for k, seg in enumerate(plan):
        lo, hi = seg.t_on_s - seg.before_s, seg.t_off_s + seg.after_s
        sel = (t >= lo) & (t <= hi)
        if sel.sum() < 50 or t[sel][-1] < seg.t_off_s:
            raise ValueError(f"segment {k + 1} ({seg.width_ms:g} ms) has too little data: was it stopped?")
        fits.append(
            fit_segment(
                t[sel],
                T[sel],
                seg.t_on_s,
                seg.x_A2,
                t_off_s=seg.t_off_s,
                pulse_width_ms=seg.width_ms,
                period_ms=period_ms,
                tick_s=tick_s,
                fit_initial_excess=k > 0,
            )
        )
        windows.append((lo, hi))
    fit = fit_thermal(fits, R_ohm, current_A, configured_ambient_C=configured_ambient_C, prior=prior)
    return ThermalResult(fit, tuple(fits), tuple(windows))


def fit_constitutive_run(
    t_s: Array, T_meas_C: Array, strain_measured: Array, load: LoadParams, lag_s: float, prior: WireParams
) -> LawComparison:
    """Fit both martensite-fraction laws (Fig. 7) to one wire's heating run with an
    encoder. The RTD lag is taken out of the reading first (T + tau dT/dt); only
    heating (the reading rising over 1 s, up to the hottest reading) counts: the model is of
    the heating branch (a cooling branch is cooling_fit's)."""
    ok = np.isfinite(T_meas_C) & np.isfinite(strain_measured)
    fresh = fresh_readings(t_s, T_meas_C) & ok
    t, T, eps = t_s[fresh], T_meas_C[fresh], strain_measured[fresh]
    if len(t) < 50:
        raise ValueError("the run has too few readings with an encoder strain (is an encoder fitted?)")
    T_true = correct_lag(t, T, lag_s)
    rate = np.gradient(T_true, t)
    # °C/s: holds and rises, not the cool-down; and only up to the hottest reading: after it the
    # one-way wire has cooled through its own (hysteretic) branch, not the heating law's.
    heating = (rate > -0.02) & (np.arange(len(t)) <= int(np.argmax(T_true)))
    if heating.sum() < 50 or np.ptp(T_true[heating]) < 10.0:
        raise ValueError("the run does not heat the wire through its transformation (span < 10 °C)")
    recovered = float(np.ptp(eps[heating]))
    if recovered < 0.25 * prior.eps_L:
        # No transformation to fit: the laws would return the prior as if it were fitted.
        raise ValueError(
            f"the wire recovered a strain of only {recovered:.2g} while heating (less than a quarter of "
            f"eps_L = {prior.eps_L:g}; hottest reading {float(np.max(T_true)):.1f} °C, "
            f"A_s {prior.A_s_C:g} °C): it did not go through its transformation"
        )
    data = [HeatingData(T_C=T_true[heating], strain=eps[heating], load=load)]
    return compare_laws(data, prior)


def feedforward_line(
    th: ThermalParams,
    ambient_C: float,
    current_A: float,
    T_lo_C: float,
    T_hi_C: float,
    margin_C: float = 2.0,
) -> tuple[float, float]:
    """The Eq. 13 line the feed-forward uses: the chord of the fitted x(dT) (Eqs. 11/12
    inverted) through the ends of the operating range, (slope A²/°C, intercept A²).

    x(dT) is convex (a1 falls with x), so the chord is exact at both ends and gives a
    little more than the steady power between them, never less. A least-squares line
    over the whole plan gives less than the steady power at small rises, and the
    paper's rule 4 (feed-forward alone while e > 2 °C) then stalls below the setpoint.
    margin_C: the chord is of x(dT + margin): aiming rule 4's 2 °C band above the
    setpoint makes the feed-forward alone cross into the band in finite time
    (benchmarks/calibrated_feedforward.py measures 0 / 1 / 2 / 3 °C).
    """
    lo = max(T_lo_C - ambient_C, 1.0)
    hi = max(T_hi_C - ambient_C, lo + 1.0)
    x_max = current_A**2
    x_lo = float(power_for_rise(lo + margin_C, th, x_max))
    x_hi = float(power_for_rise(hi + margin_C, th, x_max))
    slope = (x_hi - x_lo) / (hi - lo)
    return slope, x_lo - slope * lo


def operating_range(wire: WireParams, max_temperature_C: float) -> tuple[float, float]:
    """Where trajectories live: from just below A_s to just above A_f (°C), under the limit."""
    return wire.A_s_C - 5.0, min(wire.A_f_C + 5.0, max_temperature_C - 5.0)
