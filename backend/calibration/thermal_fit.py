"""Identification of the thermal model of section 3.1 (Eqs. 8, 11, 12, 13) from open-loop segments.

Each segment is: outputs off for idle_s, a constant PWM (pulse width dt in period P, so
x = (dt/P) I^2 in A^2) for hold_s, outputs off for cool_s. The plant (Eq. 11 as an ODE) is

    dT/dt = a1(x) R I^2 s(t) - a2 (T - T_amb),    steady rise dT_ss = (a1(x) / a2) R x

and the RTD sees T through a first-order lag tau. `fit_segment` fits one segment's
ambient (°C), dT_ss (°C), a2 (1/s), tau (s) and two nuisance terms; `fit_thermal`
combines segments into a2, the a1(x) points a1_i = a2 dT_ss_i / (R x_i), the form of
a1(x) (Eq. 12 when the data support it) and the Eq. 13 line. Everything here is pure:
no I/O, no clocks. Every estimate carries a standard uncertainty (1 sd) from the fit
covariance (residual-variance scaled, as scipy's curve_fit with absolute_sigma=False).

The one segment's fit is `thermal_segment.fit_segment` (what its model captures and why
is there); the plan of the segments is `thermal_plan`. Nothing here runs the simulated rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import stats
from scipy.optimize import least_squares

from smalab.backend.calibration.thermal_segment import Array, SegmentFit
from smalab.backend.control.feedforward import Eq13
from smalab.sim.params import ThermalParams

A1Form = Literal["two_exp", "one_exp", "constant"]


@dataclass(frozen=True)
class Combined:
    """An inverse-variance weighted mean with its consistency check."""

    value: float
    sd: float  # inflated by sqrt(chi2/dof) when that exceeds 1 (Birge ratio)
    chi2_per_dof: float  # nan with a single value
    p_value: float  # chi-square probability of the scatter (nan with a single value)
    consistent: bool  # p_value >= 0.01 (or a single value)


def combine(values: NDArray[np.floating], sds: NDArray[np.floating]) -> Combined:
    """Inverse-variance weighted mean, with a chi-square consistency check of the scatter."""
    v = np.asarray(values, dtype=np.float64)
    s = np.asarray(sds, dtype=np.float64)
    ok = np.isfinite(v) & np.isfinite(s) & (s > 0)
    if not np.any(ok):
        raise ValueError("no value with a finite positive sd to combine")
    v, s = v[ok], s[ok]
    w = 1.0 / s**2
    mean = float(np.sum(w * v) / np.sum(w))
    sd = float(1.0 / math.sqrt(float(np.sum(w))))
    if v.size == 1:
        return Combined(mean, sd, math.nan, math.nan, True)
    chi2 = float(np.sum(w * (v - mean) ** 2))
    dof = v.size - 1
    p = float(stats.chi2.sf(chi2, dof))
    return Combined(mean, sd * math.sqrt(max(1.0, chi2 / dof)), chi2 / dof, p, p >= 0.01)


@dataclass(frozen=True)
class A1Fit:
    """a1(x) = c1 exp(-k1 x) + c2 exp(-k2 x) (Eq. 12), in °C/J with x in A^2.

    one_exp uses the slow slot (c1 = k1 = 0); constant uses c2 only (k2 = 0).
    """

    form: A1Form
    c1: float
    k1_per_A2: float
    c2: float
    k2_per_A2: float
    c1_sd: float
    k1_sd_per_A2: float
    c2_sd: float
    k2_sd_per_A2: float
    chi2_per_dof: float  # against the a1 points' own (independent) sds
    aicc: dict[str, float]  # AICc of every form tried (chi2 + 2p + 2p(p+1)/(n-p-1))
    reason: str  # why this form was chosen

    def __call__(self, x_A2: NDArray[np.floating] | float) -> Array:
        x = np.asarray(x_A2, dtype=np.float64)
        return np.asarray(self.c1 * np.exp(-self.k1_per_A2 * x) + self.c2 * np.exp(-self.k2_per_A2 * x))


@dataclass(frozen=True)
class ThermalFit:
    """The thermal model identified from several segments. *_sd are 1 sd."""

    R_ohm: float
    current_A: float
    a2_per_s: float
    a2_sd_per_s: float
    a2_check: Combined  # the per-segment a2 values' consistency
    lag_s: float  # RTD lag tau, s
    lag_sd_s: float
    lag_check: Combined
    x_A2: tuple[float, ...]  # per segment
    rise_C: tuple[float, ...]  # dT_ss per segment, °C
    rise_sd_C: tuple[float, ...]
    a1_points: tuple[float, ...]  # a1_i = a2 dT_ss_i / (R x_i), °C/J (Eq. 11 solved for a1)
    a1_points_sd: tuple[float, ...]  # including the common a2 uncertainty
    a1: A1Fit
    eq13_slope_A2_per_C: float  # Eq. 13: x = slope dT + intercept
    eq13_slope_sd_A2_per_C: float
    eq13_intercept_A2: float
    eq13_intercept_sd_A2: float
    eq13_residual_rms_A2: float
    ambient_C: float  # weighted mean idle ambient, °C
    ambient_sd_C: float
    ambient_offset_C: float  # ambient_C - configured ambient (nan if none configured), °C


def _aicc(chi2: float, n: int, p: int) -> float:
    return chi2 + 2 * p + (2 * p * (p + 1) / (n - p - 1) if n - p - 1 > 0 else math.inf)


def _fit_a1_form(
    x: Array, a1: Array, sd: Array, p: int, prior: ThermalParams
) -> tuple[Array, Array, float] | None:
    """Weighted least squares of a1(x) with p = 1, 2 or 4 parameters; (theta, sd, chi2)."""

    def f(th: Array) -> Array:
        if p == 1:
            return np.full_like(x, th[0])
        if p == 2:
            return np.asarray(th[0] * np.exp(-th[1] * x))
        return np.asarray(th[0] * np.exp(-th[1] * x) + th[2] * np.exp(-th[3] * x))

    if p == 1:
        w = 1.0 / sd**2
        c = float(np.sum(w * a1) / np.sum(w))
        th = np.array([c])
        chi2 = float(np.sum(w * (a1 - c) ** 2))
        cov = np.array([[1.0 / float(np.sum(w))]])
    else:
        if p == 2:
            k0 = max(-float(np.polyfit(x, np.log(np.clip(a1, 1e-9, None)), 1)[0]), 0.0)
            starts = [np.array([float(a1[np.argmin(x)]) * math.exp(k0 * float(np.min(x))), k0])]
            lo, hi = np.array([0.0, 0.0]), np.array([1e3, 100.0])
        else:
            lo, hi = np.array([0.0, 0.0, 0.0, 0.0]), np.array([1e3, 200.0, 1e3, 100.0])
            starts = [
                np.array([prior.a1_c1, prior.a1_k1_per_A2, prior.a1_c2, prior.a1_k2_per_A2]),
                *(np.array([float(np.max(a1)) * 0.6, k1, float(np.min(a1)), 0.1]) for k1 in (2.0, 5.0, 12.0)),
            ]

        def wres(th: Array) -> Array:
            return np.asarray((f(th) - a1) / sd)

        best = None
        for st in starts:
            sol = least_squares(wres, np.clip(st, lo + 1e-9, hi - 1e-9), bounds=(lo, hi))
            if best is None or sol.cost < best.cost:
                best = sol
        assert best is not None
        th = best.x
        if p == 4 and th[1] < th[3]:  # keep term 1 the fast one
            th = th[[2, 3, 0, 1]]
        chi2 = float(2.0 * best.cost)
        eps = 1e-6
        cols = []
        for j in range(p):
            d = np.zeros(p)
            d[j] = eps * max(abs(float(th[j])), 1e-3)
            cols.append((f(th + d) - f(th - d)) / (2 * d[j]) / sd)
        Jw = np.stack(cols, axis=1)
        cov = np.linalg.pinv(Jw.T @ Jw)
    n = x.size
    dof = n - p
    if dof > 0:
        cov = cov * max(1.0, chi2 / dof)
    return th, np.sqrt(np.clip(np.diag(cov), 0.0, None)), chi2


def select_a1(
    x_A2: NDArray[np.floating],
    a1_points: NDArray[np.floating],
    a1_sd: NDArray[np.floating],
    *,
    common_rel_sd: float = 0.0,
    prior: ThermalParams | None = None,
    min_significance: float = 2.0,
) -> A1Fit:
    """Choose and fit the a1(x) form: two exponentials (Eq. 12), one, or a constant.

    Criterion (stated in the result's `reason`): a form with p parameters is tried only
    with at least p + 2 distinct x values (so AICc is defined); it is *supported* if every
    parameter is at least `min_significance` sd from 0; among supported forms the lowest
    AICc wins; the constant is always supported. a1_sd are the points' independent sds;
    common_rel_sd is a relative uncertainty shared by all points (from a2), added to the
    sd of the c's afterwards (it scales all a1 alike and does not affect the k's).
    """
    x = np.asarray(x_A2, dtype=np.float64)
    a = np.asarray(a1_points, dtype=np.float64)
    s = np.asarray(a1_sd, dtype=np.float64)
    pr = prior or ThermalParams()
    n_distinct = int(np.unique(np.round(x, 6)).size)
    results: dict[str, tuple[Array, Array, float, int]] = {}
    aicc: dict[str, float] = {}
    notes: list[str] = []
    for form, p in (("constant", 1), ("one_exp", 2), ("two_exp", 4)):
        if form != "constant" and n_distinct < p + 2:
            notes.append(f"{form} not tried ({n_distinct} distinct x < {p + 2})")
            continue
        out = _fit_a1_form(x, a, s, p, pr)
        if out is None:
            continue
        th, sd, chi2 = out
        aicc[form] = _aicc(chi2, x.size, p)
        z = np.abs(th) / np.where(sd > 0, sd, np.inf)
        if form != "constant" and not bool(np.all(z >= min_significance)):
            notes.append(f"{form} unsupported (a parameter within {min_significance:g} sd of 0)")
            continue
        results[form] = (th, sd, chi2, p)
    chosen = min(results, key=lambda k: aicc[k])
    th, sd, chi2, p = results[chosen]
    scores = ", ".join(f"{k} {v:.1f}" for k, v in aicc.items())
    reason = f"{chosen}: lowest AICc among supported forms ({scores}); {n_distinct} distinct x" + (
        f"; {'; '.join(notes)}" if notes else ""
    )

    def csd(c: float, sdc: float) -> float:
        return math.hypot(sdc, c * common_rel_sd)

    dof = max(x.size - p, 1)
    if chosen == "two_exp":
        c1, k1, c2, k2 = (float(v) for v in th)
        sds = (csd(c1, float(sd[0])), float(sd[1]), csd(c2, float(sd[2])), float(sd[3]))
    elif chosen == "one_exp":
        c1, k1, c2, k2 = 0.0, 0.0, float(th[0]), float(th[1])
        sds = (0.0, 0.0, csd(c2, float(sd[0])), float(sd[1]))
    else:
        c1, k1, c2, k2 = 0.0, 0.0, float(th[0]), 0.0
        sds = (0.0, 0.0, csd(c2, float(sd[0])), 0.0)
    return A1Fit(
        form=chosen,  # type: ignore[arg-type]
        c1=c1,
        k1_per_A2=k1,
        c2=c2,
        k2_per_A2=k2,
        c1_sd=sds[0],
        k1_sd_per_A2=sds[1],
        c2_sd=sds[2],
        k2_sd_per_A2=sds[3],
        chi2_per_dof=chi2 / dof,
        aicc=aicc,
        reason=reason,
    )


def fit_eq13(rise_C: Array, rise_sd_C: Array, x_A2: Array) -> tuple[float, float, float, float, float]:
    """Eq. 13 line x = slope dT + intercept by least squares; (slope, sd, intercept, sd, rms A^2).

    x is set exactly, dT is measured: the fit uses effective variances (slope sd_dT)^2
    plus the line's own misfit (the true dT(x) of Eq. 11/12 is not linear), i.e. the
    covariance is scaled by the residual variance when that exceeds the measurement part.
    """
    dT, sdT, x = (np.asarray(v, dtype=np.float64) for v in (rise_C, rise_sd_C, x_A2))
    if dT.size < 2 or np.unique(np.round(dT, 9)).size < 2:
        return math.nan, math.nan, math.nan, math.nan, math.nan
    A = np.stack([dT, np.ones_like(dT)], axis=1)
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    res = x - A @ coef
    n = dT.size
    s2_meas = float(np.mean((coef[0] * sdT) ** 2))
    s2 = max(float(res @ res) / (n - 2), s2_meas) if n > 2 else s2_meas
    cov = np.linalg.inv(A.T @ A) * s2
    return (
        float(coef[0]),
        float(math.sqrt(cov[0, 0])),
        float(coef[1]),
        float(math.sqrt(cov[1, 1])),
        float(np.sqrt(np.mean(res * res))),
    )


def fit_thermal(
    segments: list[SegmentFit],
    R_ohm: float,
    current_A: float,
    *,
    configured_ambient_C: float | None = None,
    prior: ThermalParams | None = None,
    min_significance: float = 2.0,
) -> ThermalFit:
    """Combine segment fits into the thermal model of Eqs. 11, 12, 13.

    a2: inverse-variance mean of the segments' a2 (sd Birge-inflated if they scatter
    more than their sds; a2_check says whether they agree). a1_i = a2 dT_ss_i / (R x_i)
    with the combined a2 (Eq. 11 solved for a1). The a1 form is chosen by `select_a1`.
    Segments with x <= 0 are used for a2, tau and ambient only.
    """
    if not segments:
        raise ValueError("no segments to combine")
    if not (R_ohm > 0 and current_A > 0):
        raise ValueError("R_ohm and current_A must be > 0")
    a2c = combine(np.array([s.a2_per_s for s in segments]), np.array([s.a2_sd_per_s for s in segments]))
    lagc = combine(np.array([s.lag_s for s in segments]), np.array([s.lag_sd_s for s in segments]))
    ambc = combine(np.array([s.ambient_C for s in segments]), np.array([s.ambient_sd_C for s in segments]))
    heated = [s for s in segments if s.x_A2 > 0 and s.rise_C > 0]
    x = np.array([s.x_A2 for s in heated])
    rise = np.array([s.rise_C for s in heated])
    rise_sd = np.array([s.rise_sd_C for s in heated])
    if x.size == 0:
        raise ValueError("no heated segment (x > 0) to identify a1")
    a1 = a2c.value * rise / (R_ohm * x)
    rel_a2 = a2c.sd / a2c.value
    a1_sd_indep = a1 * rise_sd / rise
    a1_sd = a1 * np.hypot(rise_sd / rise, rel_a2)
    a1fit = select_a1(
        x, a1, a1_sd_indep, common_rel_sd=rel_a2, prior=prior, min_significance=min_significance
    )
    m, msd, b, bsd, rms = fit_eq13(rise, rise_sd, x)
    return ThermalFit(
        R_ohm=R_ohm,
        current_A=current_A,
        a2_per_s=a2c.value,
        a2_sd_per_s=a2c.sd,
        a2_check=a2c,
        lag_s=lagc.value,
        lag_sd_s=lagc.sd,
        lag_check=lagc,
        x_A2=tuple(float(v) for v in x),
        rise_C=tuple(float(v) for v in rise),
        rise_sd_C=tuple(float(v) for v in rise_sd),
        a1_points=tuple(float(v) for v in a1),
        a1_points_sd=tuple(float(v) for v in a1_sd),
        a1=a1fit,
        eq13_slope_A2_per_C=m,
        eq13_slope_sd_A2_per_C=msd,
        eq13_intercept_A2=b,
        eq13_intercept_sd_A2=bsd,
        eq13_residual_rms_A2=rms,
        ambient_C=ambc.value,
        ambient_sd_C=ambc.sd,
        ambient_offset_C=(math.nan if configured_ambient_C is None else ambc.value - configured_ambient_C),
    )


def to_thermal_params(fit: ThermalFit, base: ThermalParams | None = None) -> ThermalParams:
    """The identified model as sim.params.ThermalParams (a2, R, Eq. 12 coefficients)."""
    b = base or ThermalParams()
    return replace(
        b,
        a2_per_s=fit.a2_per_s,
        R_ohm=fit.R_ohm,
        a1_c1=fit.a1.c1,
        a1_k1_per_A2=fit.a1.k1_per_A2,
        a1_c2=fit.a1.c2,
        a1_k2_per_A2=fit.a1.k2_per_A2,
    )


def to_eq13(fit: ThermalFit) -> Eq13:
    """The identified Eq. 13 line as smalab.backend.control.feedforward.Eq13."""
    if not (math.isfinite(fit.eq13_slope_A2_per_C) and math.isfinite(fit.eq13_intercept_A2)):
        raise ValueError("the Eq. 13 line is not identified (fewer than 2 distinct rises)")
    return Eq13(slope_A2_per_C=fit.eq13_slope_A2_per_C, intercept_A2=fit.eq13_intercept_A2)
