"""One open-loop segment's fit (section 3.1's plant through the RTD lag): its ambient (°C),
dT_ss (°C), a2 (1/s), tau (s) and two nuisance terms; `thermal_fit` combines segments.
Pure: no I/O, no clocks.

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
Pass fresh RTD readings: the sim (and the RTD) hold a value between 50 Hz conversions;
a held value is up to 20 ms old and would bias tau by ~10 ms (the headless helpers in
`smalab.backend.sim_identification` return the readings at the conversion instants only).
Nothing here runs the simulated rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter

Array = NDArray[np.float64]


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
