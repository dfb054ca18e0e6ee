"""A heating plan for a whole trajectory, optimised before the run (the `planned` controller).

The trajectory is known at run start, so the pulse width of every PWM period can
be chosen ahead against an internal model of the plant that includes what the
`model` controller's inversion leaves out: Eq. 12's a1 depends on the power
averaged over the last second (`power_window_s`), so a burst after low duty
heats faster than full power held (benchmarks.tracking_floor).

The internal model, per loop tick k (tick_s, 2 ms):
    s_k    = the share of tick k that is on (the period's width laid from its start),
    xbar_k = I^2 * mean(s over the window ending at k)            (Eq. 12's x)
    u_k    = a1(xbar_k) R I^2 s_k                                  (heating, °C/s)
    T_k+1  = alpha T_k + beta u_k     (Eq. 8 integrated exactly, T above the room)
    m_k+1  = g m_k + (1 - g) T_k+1    (the RTD's first-order lag)
and the loss is sum over RTD conversions of (m - reference)^2: the paper's figure
with the RTD's noise left out, plus, weighted, the wire running ahead of its RTD
(T - m)^2: the strain figure's error (the model's strain at the reading against the
encoder's at the true wire). `lag_weight` weighs it alike everywhere; `strain_weight`
weighs the strain error it makes, (d eps/dT (T - m) / 1e-3)^2, with the model
wire's slope at the reference (Eq. 3 with Eq. 7): 60 times larger at 40 °C than at
62 °C, so the plan gives up tracking only where the strain is sensitive. The
widths are found by L-BFGS-B (scipy) in [0, P] with the gradient by the adjoint
of the two recursions and of the window's sum. Pure: no clock, no I/O; the CPU it takes is the caller's (about
11 s for a 120 s trajectory at a 20 ms period, 600 iterations: docs/tuning.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, minimize
from scipy.signal import lfilter

from smalab.backend.trajectories import Sampled
from smalab.sim import constitutive
from smalab.sim.params import RigParams, RTDParams, ThermalParams, WireParams

Array = NDArray[np.float64]
TICK_S = RigParams().tick_s  # the loop's tick the plan is laid on, s
CONVERSION_S = 1.0 / RTDParams().conversion_hz  # the RTD's conversion interval the loss samples, s
STRAIN_UNIT = 1e-3  # the strain error the weight counts in (1e-3 of strain ~ 1 °C at 1e-3/°C)


def strain_slope(T_C: Array, wire: WireParams, sigma_MPa: float) -> Array:
    """d eps / dT of the wire's strain still to recover (Eq. 3), per °C, by central difference."""
    h = 0.01
    up = constitutive.strain(T_C + h, sigma_MPa, wire)
    down = constitutive.strain(T_C - h, sigma_MPa, wire)
    return np.asarray((up - down) / (2 * h), dtype=np.float64)


@dataclass(frozen=True)
class HeatingPlan:
    """Per PWM period p (starting at p * period_s): the planned width and what the
    internal model predicts at the period's start."""

    period_s: float
    width_ms: Array
    T_true_C: Array  # the wire's true temperature
    T_lagged_C: Array  # the RTD element (what a noiseless reading shows)
    power_hist: Array  # s of the window's ticks before the run (the plan's start state)
    rms_C: float  # the plan's own figure: lagged temperature vs the reference, °C

    def at(self, t_s: float) -> int:
        """The period index for trajectory time t_s (clamped to the plan)."""
        return min(max(round(t_s / self.period_s), 0), len(self.width_ms) - 1)


def a1(x: Array | float, th: ThermalParams) -> Array:
    """Eq. 12."""
    return np.asarray(th.a1_c1 * np.exp(-th.a1_k1_per_A2 * x) + th.a1_c2 * np.exp(-th.a1_k2_per_A2 * x))


def _da1(x: Array, th: ThermalParams) -> Array:
    return np.asarray(
        -th.a1_k1_per_A2 * th.a1_c1 * np.exp(-th.a1_k1_per_A2 * x)
        - th.a1_k2_per_A2 * th.a1_c2 * np.exp(-th.a1_k2_per_A2 * x)
    )


def holding_share(rise_C: float, th: ThermalParams, current_A: float) -> float:
    """The duty that holds rise_C above the room (Eqs. 11/12), in [0, 1]."""
    I2 = current_A**2
    if rise_C <= 0:
        return 0.0

    def excess(x: float) -> float:
        return float(a1(x, th)) * th.R_ohm * x / th.a2_per_s - rise_C

    if excess(I2) <= 0:
        return 1.0
    return float(brentq(excess, 0.0, I2)) / I2


class PlanModel:
    """The internal model over a whole run, with the loss and its gradient in the widths."""

    def __init__(
        self,
        ref: Sampled,
        *,
        ambient_C: float,
        current_A: float,
        period_ms: float,
        sensor_lag_s: float,
        th: ThermalParams,
        start_C: float | None,
        lag_weight: float = 0.0,
        strain_weight: float = 0.0,
        wire: WireParams | None = None,
        sigma_MPa: float = 0.0,
    ) -> None:
        self.th, self.I2 = th, current_A**2
        self.tpp = max(1, round(period_ms / 1000.0 / TICK_S))  # ticks per period
        self.n_per = math.ceil(ref.duration_s / (self.tpp * TICK_S) - 1e-9)
        self.nt = self.n_per * self.tpp
        self.win = max(1, round(th.power_window_s / TICK_S))
        self.conv = max(1, round(CONVERSION_S / TICK_S))
        self.alpha = math.exp(-th.a2_per_s * TICK_S)
        self.beta = (1.0 - self.alpha) / th.a2_per_s
        self.g = math.exp(-TICK_S / sensor_lag_s) if sensor_lag_s > 0 else 0.0
        self.ambient = ambient_C
        # Start: at rest at start_C (after a preheat), or at rest in the room.
        self.rise0 = (start_C - ambient_C) if start_C is not None else 0.0
        share = holding_share(self.rise0, th, current_A)
        self.hist = np.full(self.win - 1, share)
        self.tick_in = np.arange(self.nt) % self.tpp
        self.period_of = np.arange(self.nt) // self.tpp
        # The loss samples the lagged temperature at each conversion (end of ticks
        # conv-1, 2 conv-1, ...), read from the next tick on against the reference then.
        self.sampled = np.arange(self.conv - 1, self.nt - 1, self.conv)
        t_read = (self.sampled + 1).astype(np.float64) * TICK_S
        self.ref_rise = ref.reference_at(t_read + 1e-9) - ambient_C
        # Per sample: the weight on the wire's lead over its RTD (a constant, or the strain's).
        self.lag_weight = np.full(len(self.sampled), float(lag_weight))
        if strain_weight > 0:
            slope = strain_slope(self.ref_rise + ambient_C, wire or WireParams(), sigma_MPa)
            self.lag_weight += strain_weight * np.square(slope / STRAIN_UNIT)

    def simulate(self, w_ticks: Array) -> tuple[Array, Array, Array, Array]:
        """(s, xbar, T rise, lagged rise) per tick for widths in ticks per period."""
        s = np.clip(w_ticks[self.period_of] - self.tick_in, 0.0, 1.0)
        csum = np.concatenate([[0.0], np.cumsum(np.concatenate([self.hist, s]))])
        xbar = (csum[self.win :] - csum[: -self.win]) * self.I2 / self.win
        u = self.th.R_ohm * self.I2 * s * a1(xbar, self.th)
        T, _ = lfilter([self.beta], [1.0, -self.alpha], u, zi=[self.alpha * self.rise0])
        m, _ = lfilter([1.0 - self.g], [1.0, -self.g], T, zi=[self.g * self.rise0])
        return s, xbar, np.asarray(T), np.asarray(m)

    def loss(self, w_ticks: Array) -> tuple[float, Array]:
        s, xbar, T, m = self.simulate(w_ticks)
        res = m[self.sampled] - self.ref_rise
        ahead = T[self.sampled] - m[self.sampled]  # the wire ahead of its RTD (the strain figure)
        gm = np.zeros(self.nt)
        gm[self.sampled] = 2.0 * res - 2.0 * self.lag_weight * ahead
        gT = lfilter([1.0 - self.g], [1.0, -self.g], gm[::-1])[::-1]  # adjoint of the lag
        gT[self.sampled] += 2.0 * self.lag_weight * ahead
        gu = self.beta * lfilter([1.0], [1.0, -self.alpha], gT[::-1])[::-1]  # adjoint of Eq. 8
        gs = gu * self.th.R_ohm * self.I2 * a1(xbar, self.th)
        # s_j enters xbar_k for k in [j, j + win - 1].
        gx = gu * self.th.R_ohm * self.I2 * s * _da1(xbar, self.th) * self.I2 / self.win
        cg = np.concatenate([[0.0], np.cumsum(gx)])
        k = np.arange(self.nt)
        gs = gs + cg[np.minimum(k + self.win, self.nt)] - cg[k]
        # ds/dw: 1 on the tick the width ends in (the right derivative; the left one at P).
        into = w_ticks[self.period_of] - self.tick_in
        full = (w_ticks[self.period_of] >= self.tpp) & (self.tick_in == self.tpp - 1)
        inside = ((into >= 0) & (into < 1)) | full
        gw = np.bincount(self.period_of, weights=gs * inside, minlength=self.n_per)
        return float(np.sum(res**2) + np.sum(self.lag_weight * ahead**2)), gw.astype(np.float64)


def plan_heating(
    ref: Sampled,
    *,
    ambient_C: float,
    current_A: float,
    period_ms: float,
    sensor_lag_s: float,
    th: ThermalParams,
    start_C: float | None,
    iterations: int = 600,
    lag_weight: float = 0.0,
    max_width_ms: float | None = None,
    strain_weight: float = 0.0,
    wire: WireParams | None = None,
    sigma_MPa: float = 0.0,
) -> HeatingPlan:
    """The widths for every period of ref (see the module's docstring). start_C: the
    wire at rest there when the clock starts (a preheat), None: at rest in the room.
    max_width_ms: the widest pulse the run allows (the instrument's clamp; None: the period).
    wire, sigma_MPa: the model wire and its load for strain_weight (default the paper's,
    unloaded)."""
    model = PlanModel(
        ref,
        ambient_C=ambient_C,
        current_A=current_A,
        period_ms=period_ms,
        sensor_lag_s=sensor_lag_s,
        th=th,
        start_C=start_C,
        lag_weight=lag_weight,
        strain_weight=strain_weight,
        wire=wire,
        sigma_MPa=sigma_MPa,
    )
    w0 = np.full(model.n_per, model.hist[0] * model.tpp if len(model.hist) else 0.0)
    widest = math.inf if max_width_ms is None else max_width_ms
    result = minimize(
        model.loss,
        w0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, min(float(model.tpp), widest / 1000.0 / TICK_S))] * model.n_per,
        options={"maxiter": iterations, "maxfun": 4 * iterations, "ftol": 1e-15, "gtol": 1e-12},
    )
    w = np.asarray(result.x, dtype=np.float64)
    _, _, T, m = model.simulate(w)
    starts = np.arange(model.n_per) * model.tpp - 1  # the state at the end of the tick before
    T_start = np.where(starts >= 0, T[np.maximum(starts, 0)], model.rise0) + ambient_C
    m_start = np.where(starts >= 0, m[np.maximum(starts, 0)], model.rise0) + ambient_C
    return HeatingPlan(
        period_s=model.tpp * TICK_S,
        width_ms=w * TICK_S * 1000.0,
        T_true_C=T_start,
        T_lagged_C=m_start,
        power_hist=model.hist.copy(),
        rms_C=float(np.sqrt(np.mean(np.square(m[model.sampled] - model.ref_rise)))),
    )
