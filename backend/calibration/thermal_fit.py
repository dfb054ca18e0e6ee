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

What the segment model captures and why:
- the PWM ripple: when the pulse width and period are given, the model input is the
  actual on/off pattern (pulse at the start of each period), not its average, so the
  200 ms ripple does not bias tau or dT_ss;
- an onset lead: in the simulated rig a1 is evaluated at the power averaged over the
  last power_window_s (1 s), so the first second after switch-on heats harder than
  the steady a1(x) (a1 falls with x). That extra heat is modelled as `lead` seconds of
  extra full-power heating spread over `onset_window_s` with a falling ramp. Without it
  tau is biased by ~0.4 s. The default 0.7 s (not 1 s) fits the sim best: the extra heat
  is front-loaded since a1 falls steeply at small x (residual tau bias < 1 %; with 1 s
  it is -2 %, with no averaging window at all the fit is unbiased). On hardware the
  same term absorbs relay and phase effects.
  tau is identified mostly by the switch-off kink (the cooling part has no such term),
  so give t_off_s and include the cooling when tau matters;
- an initial excess: the wire may still be cooling from the previous segment; the
  model lets T start at T_amb + y0 decaying with a2 (off by default: pass
  fit_initial_excess=True when segments run back to back with short cooling).
The identification's plan is here too: `default_plan` chooses the widths (x spanning both
exponentials of Eq. 12) and `segment_switch` lays out one segment's switch pattern.
Pass fresh RTD readings: the sim (and the RTD) hold a value between 50 Hz conversions;
a held value is up to 20 ms old and would bias tau by ~10 ms (the headless helpers in
`smalab.backend.sim_identification` return the readings at the conversion instants only).
Nothing here runs the simulated rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import stats
from scipy.optimize import least_squares
from scipy.signal import lfilter

from smalab.backend.control.feedforward import Eq13
from smalab.sim import thermal
from smalab.sim.params import ThermalParams

Array = NDArray[np.float64]
A1Form = Literal["two_exp", "one_exp", "constant"]


# --------------------------------------------------------------------------- one segment


@dataclass(frozen=True)
class SegmentFit:
    """One open-loop segment's fit. *_sd are standard uncertainties (1 sd)."""

    x_A2: float  # power parameter of the hold, (dt/P) I^2, A^2
    ambient_C: float  # idle level before t_on, °C
    ambient_sd_C: float
    rise_C: float  # dT_ss, steady rise above ambient (Eq. 11), °C
    rise_sd_C: float
    a2_per_s: float  # plant rate (Eq. 8/11), 1/s
    a2_sd_per_s: float
    lag_s: float  # RTD first-order lag tau, s
    lag_sd_s: float
    onset_lead_s: float  # extra full-power heating just after switch-on, s (see module doc)
    onset_lead_sd_s: float
    initial_excess_C: float  # T - T_amb at the first sample (0 unless fitted), °C
    initial_excess_sd_C: float
    cov_rise_a2: float  # covariance of (rise_C, a2_per_s), °C/s
    residual_rms_C: float
    n_samples: int
    hold_s: float  # duration of the hold covered by the data, s
    reached_steady: bool  # the hold lasted >= 3 / a2 (95 % of the rise)
    converged: bool
    message: str


def _pwm_columns(
    n_grid: int,
    k_on: int,
    k_off: int,
    width_ticks: int | None,
    period_ticks: int | None,
    window_ticks: int,
) -> tuple[Array, Array]:
    """Per-tick heating shape: main (mean 1 over whole periods) and onset-lead (sum*dt = 1 later)."""
    s = np.zeros(n_grid)
    k = np.arange(n_grid)
    on = (k >= k_on) & (k < k_off)
    if width_ticks is not None and period_ticks is not None:
        duty = width_ticks / period_ticks
        s[on] = (((k[on] - k_on) % period_ticks) < width_ticks).astype(np.float64) / duty
    else:
        s[on] = 1.0
    ramp = np.clip(1.0 - (k - k_on) / max(window_ticks, 1), 0.0, None) * (k >= k_on)
    q = s * ramp
    return s, q


@dataclass(frozen=True)
class _Grid:
    dt: float
    n: int  # grid nodes 0..n (n input intervals)
    s: Array  # main heating shape per interval (n,)
    q: Array  # onset-lead shape per interval (n,), normalised so sum(q) * dt = 1
    idx: NDArray[np.int64]  # sample i lies between node idx and idx + 1
    frac: Array


def _make_grid(
    t: Array,
    t_on: float,
    t_off: float | None,
    dt: float,
    width_ms: float | None,
    period_ms: float | None,
    onset_window_s: float,
) -> _Grid:
    g0_ticks = math.floor((float(t[0]) - t_on) / dt + 1e-9) - 1
    g0 = t_on + g0_ticks * dt
    n = math.ceil((float(t[-1]) - g0) / dt - 1e-9) + 1
    k_on = -g0_ticks
    k_off = n if t_off is None else k_on + round((t_off - t_on) / dt)
    wt = None if width_ms is None else round(width_ms * 1e-3 / dt)
    pt = None if period_ms is None else round(period_ms * 1e-3 / dt)
    if wt is not None and pt is not None and not (0 < wt <= pt):
        raise ValueError(f"pulse width {width_ms} ms must be in (0, period {period_ms} ms]")
    s, q = _pwm_columns(n, k_on, min(k_off, n), wt, pt, round(onset_window_s / dt))
    total = float(q.sum()) * dt
    q = q / total if total > 0 else q
    pos = (t - g0) / dt
    idx = np.clip(np.floor(pos + 1e-9).astype(np.int64), 0, n - 1)
    frac = np.clip(pos - idx, 0.0, 1.0)
    return _Grid(dt=dt, n=n, s=s, q=q, idx=idx, frac=frac)


def _basis(grid: _Grid, a2: float, tau: float) -> Array:
    """Sensor responses at the samples to: unit rise (main), unit lead energy, unit initial excess.

    Plant per tick exactly as the sim: y[k+1] = alpha y[k] + beta h[k], alpha = exp(-a2 dt),
    beta = (1 - alpha)/a2, h the heating rate (°C/s); sensor m[k+1] = g m[k] + (1 - g) y[k+1].
    """
    dt = grid.dt
    alpha = math.exp(-a2 * dt)
    beta = (1.0 - alpha) / a2
    gamma = math.exp(-dt / tau) if tau > 0 else 0.0
    h = np.stack([a2 * grid.s, a2 * grid.q, np.zeros(grid.n)], axis=1)  # (n, 3), per unit rise
    y0 = np.array([0.0, 0.0, 1.0])
    y, _ = lfilter([beta], [1.0, -alpha], h, axis=0, zi=(alpha * y0)[None, :])
    m, _ = lfilter([1.0 - gamma], [1.0, -gamma], y, axis=0, zi=(gamma * y0)[None, :])
    nodes = np.concatenate([y0[None, :], m], axis=0)  # (n + 1, 3) at nodes 0..n
    f = grid.frac[:, None]
    return np.asarray((1.0 - f) * nodes[grid.idx] + f * nodes[grid.idx + 1])


def _model(theta: Array, basis: Array) -> Array:
    amb, rise, _a2, _tau, lead, y0 = theta
    return np.asarray(amb + rise * basis[:, 0] + rise * lead * basis[:, 1] + y0 * basis[:, 2])


def fit_segment(
    t_s: NDArray[np.floating],
    T_C: NDArray[np.floating],
    t_on_s: float,
    x_A2: float,
    *,
    t_off_s: float | None = None,
    pulse_width_ms: float | None = None,
    period_ms: float | None = None,
    tick_s: float = 0.002,
    onset_window_s: float = 0.7,
    fit_initial_excess: bool = False,
    a2_guess_per_s: float = 0.05,
    lag_guess_s: float = 0.3,
) -> SegmentFit:
    """Fit one open-loop segment (Eq. 11 step response through the RTD lag).

    t_s: sample times (s, increasing); T_C: fresh RTD readings (°C); t_on_s: switch-on
    time; x_A2: the hold's power parameter; t_off_s: switch-off time if the data include
    the cooling (recommended: it identifies tau and a2 independently of the onset).
    pulse_width_ms/period_ms: the PWM, to model the ripple (else the average power is
    used). tick_s: the loop tick the switching is aligned to. A segment that ends before
    reaching steady still gives dT_ss, with the larger sd that the covariance says.
    """
    t = np.asarray(t_s, dtype=np.float64)
    y = np.asarray(T_C, dtype=np.float64)
    if t.ndim != 1 or t.shape != y.shape or t.size < 10:
        raise ValueError("t_s and T_C must be 1-D arrays of the same length (>= 10 samples)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y)) and np.all(np.diff(t) > 0)):
        raise ValueError("t_s must be finite and increasing and T_C finite")
    if not (t[0] < t_on_s < t[-1]):
        raise ValueError("t_on_s must lie inside the data (some idle samples are needed)")
    if t_off_s is not None and not (t_on_s < t_off_s):
        raise ValueError("t_off_s must come after t_on_s")
    if (pulse_width_ms is None) != (period_ms is None):
        raise ValueError("give both pulse_width_ms and period_ms, or neither")
    grid = _make_grid(t, t_on_s, t_off_s, tick_s, pulse_width_ms, period_ms, onset_window_s)

    idle = t < t_on_s
    amb0 = float(np.mean(y[idle]))
    t_hold_end = t[-1] if t_off_s is None else min(t_off_s, float(t[-1]))
    hold = (t >= t_on_s) & (t <= t_hold_end)
    rise0 = max(float(np.max(y[hold]) - amb0), 1e-3) if np.any(hold) else 1.0
    theta0 = np.array([amb0, rise0, a2_guess_per_s, lag_guess_s, 0.0, 0.0])
    lo = np.array([-100.0, 0.0, 1e-4, 0.0, -5.0, -100.0])
    hi = np.array([200.0, 1000.0, 5.0, 10.0, 5.0, 100.0])
    free = np.array([True, True, True, True, True, fit_initial_excess])

    def full(p: Array) -> Array:
        th = theta0.copy()
        th[free] = p
        return th

    def resid(p: Array) -> Array:
        th = full(p)
        return _model(th, _basis(grid, float(th[2]), float(th[3]))) - y

    def jac(p: Array) -> Array:
        th = full(p)
        amb, rise, a2, tau, lead, y0 = (float(v) for v in th)
        b = _basis(grid, a2, tau)
        cols = [np.ones_like(y), b[:, 0] + lead * b[:, 1]]
        for j, val in ((2, a2), (3, tau)):
            h = 1e-5 * max(abs(val), 1e-2)
            up, dn = th.copy(), th.copy()
            up[j] += h
            dn[j] = max(val - h, lo[j])
            cols.append(
                (
                    _model(up, _basis(grid, float(up[2]), float(up[3])))
                    - _model(dn, _basis(grid, float(dn[2]), float(dn[3])))
                )
                / (up[j] - dn[j])
            )
        cols.extend([rise * b[:, 1], b[:, 2]])
        return np.stack(cols, axis=1)[:, free]

    sol = least_squares(resid, theta0[free], jac=jac, bounds=(lo[free], hi[free]), x_scale="jac")
    th = full(sol.x)
    r = sol.fun
    n, p = r.size, int(free.sum())
    s2 = float(r @ r) / max(n - p, 1)
    J = jac(sol.x)
    cov_free = np.linalg.pinv(J.T @ J) * s2
    cov = np.zeros((6, 6))
    cov[np.ix_(free, free)] = cov_free
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    a2 = float(th[2])
    hold_s = float(t_hold_end - t_on_s)
    return SegmentFit(
        x_A2=float(x_A2),
        ambient_C=float(th[0]),
        ambient_sd_C=float(sd[0]),
        rise_C=float(th[1]),
        rise_sd_C=float(sd[1]),
        a2_per_s=a2,
        a2_sd_per_s=float(sd[2]),
        lag_s=float(th[3]),
        lag_sd_s=float(sd[3]),
        onset_lead_s=float(th[4]),
        onset_lead_sd_s=float(sd[4]),
        initial_excess_C=float(th[5]),
        initial_excess_sd_C=float(sd[5]),
        cov_rise_a2=float(cov[1, 2]),
        residual_rms_C=float(np.sqrt(np.mean(r * r))),
        n_samples=n,
        hold_s=hold_s,
        reached_steady=hold_s * a2 >= 3.0,
        converged=bool(sol.success),
        message=str(sol.message),
    )


# --------------------------------------------------------------------------- combining segments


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


# --------------------------------------------------------------------------- the plan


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
