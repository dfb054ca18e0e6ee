"""Calibration of the constitutive model (Eqs. 3-7) from heating runs with an encoder.

Data: a slow (quasi-static) heating ramp under a known load, with the RTD reading T
(°C) and the strain measured by the encoder (Eq. 2 then Eq. 1, `sim.geometry.
measured_strain`). The model is `sim.constitutive.strain(T, sigma, wire)`: Tanaka's
exponential law (Eq. 7) or the Liang-Rogers cosine law (Eq. 6) for the martensite
fraction on heating, with E(xi) of Eq. 4.

Why quasi-static: the RTD lags the wire by tau (~0.3 s), so at a heating rate r the
reading is low by about r tau (0.2 °C/s -> 0.06 °C, i.e. A_s low by as much). A slow
ramp keeps T_meas ~= T_true (and satisfies the paper's strain-rate limit, 0.0005 1/s);
`correct_lag` removes most of the remaining offset with T + tau dT/dt.

What is identifiable:
- A_s, A_f and eps_L: always (the ramp has to cross the transformation and go well
  above A_f, since the exponential law only reaches xi = 0.01 at A_f).
- C_A: only with several stress levels (or a spring, whose stress changes along the
  run). Under one stress sigma only A_s + sigma / C_A is seen, so C_A is held at its
  prior and A_s is "A_s given that C_A".
- E_A, E_M: the plateaus are eps_L + sigma/E_M (martensite) and sigma/E_A (austenite);
  with one load that is two numbers for three unknowns, so the moduli are held at their
  priors unless several loads (or a spring) are given.
A parameter that the rules free but whose fitted sd exceeds half its value is fixed
at its prior and reported as not identifiable.

Uncertainties: the Jacobian covariance scaled by the residual variance and by
n / n_distinct(strain): the encoder quantises the strain, so samples sharing a count
share their error (a plateau is one count, +-half a count of strain ~ 1.6e-5 with the
default encoder); treating them as independent would understate the sds ~5x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from smalab.backend.control.feedforward import model_width_ms
from smalab.sim import constitutive
from smalab.sim.geometry import measured_strain
from smalab.sim.params import Law, LoadParams, RigParams, ThermalParams, WireParams
from smalab.sim.rig import SimRig, conversion_ticks

Array = NDArray[np.float64]

PARAMS = ("A_s_C", "A_f_C", "C_A_MPa_per_C", "eps_L", "E_A_MPa", "E_M_MPa")


@dataclass(frozen=True)
class HeatingData:
    """One heating run: per-sample measured temperature (°C) and strain (1), and the load."""

    T_C: Array
    strain: Array
    load: LoadParams

    def stress_MPa(self, eps_L: float) -> Array:
        """The stress on the wire per sample; for a spring from the measured strain."""
        if self.load.kind == "constant":
            return np.full(self.T_C.shape, self.load.sigma_MPa)
        return np.asarray(self.load.sigma_MPa + self.load.stiffness_MPa * (eps_L - self.strain))


@dataclass(frozen=True)
class ParamEstimate:
    name: str
    value: float
    sd: float  # 1 sd; 0 when fixed
    fitted: bool
    note: str  # e.g. "fixed at prior: one stress level"


@dataclass(frozen=True)
class ConstitutiveFit:
    law: Law
    params: dict[str, ParamEstimate]
    wire: WireParams  # the prior with the fitted values
    residual_rms: float  # strain, 1
    n_samples: int
    n_free: int
    aic: float  # n ln(SSR / n) + 2 p
    converged: bool

    def value(self, name: str) -> float:
        return self.params[name].value

    def sd(self, name: str) -> float:
        return self.params[name].sd


def correct_lag(
    t_s: NDArray[np.floating], T_C: NDArray[np.floating], lag_s: float, window_s: float = 2.0
) -> Array:
    """First-order lag compensation T + tau dT/dt, the slope by a centred moving least-squares line."""
    t = np.asarray(t_s, dtype=np.float64)
    T = np.asarray(T_C, dtype=np.float64)
    if lag_s == 0 or t.size < 3:
        return T.copy()
    dt = float(np.median(np.diff(t)))
    half = max(1, round(window_s / dt / 2))
    k = np.arange(-half, half + 1, dtype=np.float64)
    kern = k / float(np.sum(k * k)) / dt  # slope of a least-squares line through 2 half + 1 points
    pad = np.pad(T, half, mode="edge")
    slope = np.convolve(pad, kern[::-1], mode="valid")
    return np.asarray(T + lag_s * slope)


def _stress_levels(data: list[HeatingData], prior: WireParams) -> tuple[int, float, bool]:
    """(distinct constant stress levels, stress span MPa, any spring)."""
    levels: list[float] = []
    spring = False
    lo, hi = math.inf, -math.inf
    for d in data:
        s = d.stress_MPa(prior.eps_L)
        lo, hi = min(lo, float(np.min(s))), max(hi, float(np.max(s)))
        if d.load.kind == "spring" and d.load.stiffness_MPa * prior.eps_L >= 10.0:
            spring = True
        else:
            levels.append(round(d.load.sigma_MPa))
    return len(set(levels)), hi - lo, spring


def _wire_from(theta: Array, names: list[str], base: WireParams) -> WireParams:
    vals = {n: float(v) for n, v in zip(names, theta, strict=True)}
    if "A_f_C" in vals and "A_s_C" in vals:
        vals["A_f_C"] = vals["A_s_C"] + vals["A_f_C"]  # A_f is fitted as the width A_f - A_s
    elif "A_f_C" in vals:
        vals["A_f_C"] = base.A_s_C + vals["A_f_C"]
    return replace(base, **vals)  # type: ignore[arg-type]


def fit_constitutive(
    data: list[HeatingData],
    law: Law,
    prior: WireParams | None = None,
    *,
    max_rel_sd: float = 0.5,
    min_span_MPa: float = 10.0,
) -> ConstitutiveFit:
    """Fit A_s, A_f, eps_L (and C_A, E_A, E_M when identifiable) for one law.

    Least squares of measured minus model strain over all samples; sds from the
    Jacobian covariance scaled by the residual variance (1 sd).
    """
    if not data:
        raise ValueError("no heating data")
    base = replace(prior or WireParams(), law=law)
    n_levels, span, spring = _stress_levels(data, base)
    several = spring or (n_levels >= 2 and span >= min_span_MPa)
    why_fixed = "one stress level" if not several else ""
    free = ["A_s_C", "A_f_C", "eps_L"] + (["C_A_MPa_per_C", "E_A_MPa", "E_M_MPa"] if several else [])
    notes: dict[str, str] = {}
    T = np.concatenate([d.T_C for d in data])
    eps = np.concatenate([d.strain for d in data])
    if not (np.all(np.isfinite(T)) and np.all(np.isfinite(eps))):
        raise ValueError("T_C and strain must be finite")

    while True:
        names = free
        x0 = np.array([base.A_f_C - base.A_s_C if n == "A_f_C" else getattr(base, n) for n in names])
        scale = np.abs(x0) + np.array([1.0 if n in ("A_s_C", "A_f_C") else 0.0 for n in names])

        def resid(z: Array, names: list[str] = names, scale: Array = scale) -> Array:
            w = _wire_from(z * scale, names, base)
            sig = np.concatenate([d.stress_MPa(w.eps_L) for d in data])
            return np.asarray(constitutive.strain(T, sig, w) - eps)

        lo = np.array([-1e3 if n == "A_s_C" else 1e-6 for n in names]) / scale
        hi = np.full(len(names), np.inf)
        sol = least_squares(resid, x0 / scale, bounds=(lo, hi), diff_step=np.full(len(names), 1e-6))
        r = sol.fun
        n, p = r.size, len(names)
        s2 = float(r @ r) / max(n - p, 1)
        # Encoder quantisation makes the errors of all samples on one count level one
        # error (a plateau is a single count): count each distinct strain value once.
        n_eff = max(int(np.unique(eps).size), p + 1)
        J = np.asarray(sol.jac, dtype=np.float64)
        cov = np.linalg.pinv(J.T @ J) * s2 * max(1.0, n / n_eff)
        theta = sol.x * scale
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * scale
        bad = [
            nm
            for nm, v, s in zip(names, theta, sd, strict=True)
            if nm not in ("A_s_C", "A_f_C", "eps_L") and not (s <= max_rel_sd * abs(v))
        ]
        if not bad:
            break
        for nm in bad:
            notes[nm] = f"fixed at prior: not identifiable (sd > {max_rel_sd:g} of the value)"
        free = [nm for nm in free if nm not in bad]

    wire = _wire_from(theta, names, base)
    est: dict[str, ParamEstimate] = {}
    for nm in PARAMS:
        if nm in names:
            i = names.index(nm)
            if nm == "A_f_C":
                # A_f = A_s + width: var = var(A_s) + var(w) + 2 cov
                j = names.index("A_s_C")
                var = (
                    cov[i, i] * scale[i] ** 2
                    + cov[j, j] * scale[j] ** 2
                    + 2 * cov[i, j] * scale[i] * scale[j]
                )
                est[nm] = ParamEstimate(nm, wire.A_f_C, math.sqrt(max(var, 0.0)), True, "")
            else:
                est[nm] = ParamEstimate(nm, float(getattr(wire, nm)), float(sd[i]), True, "")
        else:
            note = notes.get(nm, f"fixed at prior: {why_fixed}" if why_fixed else "fixed at prior")
            est[nm] = ParamEstimate(nm, float(getattr(wire, nm)), 0.0, False, note)
    ssr = float(r @ r)
    return ConstitutiveFit(
        law=law,
        params=est,
        wire=wire,
        residual_rms=math.sqrt(ssr / n),
        n_samples=n,
        n_free=p,
        aic=n * math.log(max(ssr, 1e-300) / n) + 2 * p,
        converged=bool(sol.success),
    )


@dataclass(frozen=True)
class LawComparison:
    """Fig. 7: which martensite-fraction law fits the heating data better."""

    tanaka: ConstitutiveFit
    liang_rogers: ConstitutiveFit
    better: Law  # lower AIC
    delta_aic: float  # AIC(worse) - AIC(better), > 10: decisive
    summary: str


def compare_laws(data: list[HeatingData], prior: WireParams | None = None) -> LawComparison:
    """Fit both laws to the same data and compare them by AIC (same number of parameters)."""
    ta = fit_constitutive(data, "tanaka", prior)
    lr = fit_constitutive(data, "liang_rogers", prior)
    better: Law = "tanaka" if ta.aic <= lr.aic else "liang_rogers"
    d = abs(ta.aic - lr.aic)
    summary = (
        f"{better} fits better: residual RMS tanaka {ta.residual_rms:.3g}, liang_rogers "
        f"{lr.residual_rms:.3g} (strain); delta AIC {d:.1f}" + (" (decisive)" if d > 10 else " (weak)")
    )
    return LawComparison(ta, lr, better, d, summary)


# --------------------------------------------------------------------------- data on the sim


def heating_ramp_switch(
    ambient_C: float,
    T_end_C: float,
    rate_C_per_s: float,
    current_A: float,
    period_ms: float,
    tick_s: float,
    th: ThermalParams,
    *,
    settle_s: float = 5.0,
    hold_end_s: float = 20.0,
) -> NDArray[np.bool_]:
    """Open-loop switch pattern (n_ticks,) for a slow heating ramp from ambient to T_end_C.

    Each period's width is the model feed-forward (Eqs. 11/12 inverted plus the rate
    term, smalab.backend.control.feedforward.model_width_ms) for the ramp's next value; with
    the true ThermalParams the wire follows the ramp to within a fraction of a °C.
    """
    per = round(period_ms * 1e-3 / tick_s)
    ramp_s = (T_end_C - ambient_C) / rate_C_per_s
    n_per = math.ceil((settle_s + ramp_s + hold_end_s) / (per * tick_s))
    sw = np.zeros(n_per * per, dtype=np.bool_)
    for k in range(n_per):
        t_end = (k + 1) * per * tick_s - settle_s
        if t_end <= 0:
            continue
        target = min(ambient_C + rate_C_per_s * t_end, T_end_C)
        rate = rate_C_per_s if target < T_end_C else 0.0
        w = model_width_ms(target, rate, ambient_C, current_A, period_ms, th)
        sw[k * per : k * per + round(w * 1e-3 / tick_s)] = True
    return sw


def run_heating_on_sim(switch: NDArray[np.bool_], rig: RigParams, seed: int) -> tuple[Array, Array, Array]:
    """Run a heating pattern on a fresh SimRig; (t_s, T_meas_C, measured strain) at the RTD conversions."""
    sim = SimRig(rig, seed)
    sw = np.zeros((switch.size, rig.n_wires), dtype=np.bool_)
    sw[:, 0] = switch
    block = sim.step(sw)
    i = np.arange(conversion_ticks(rig) - 1, switch.size, conversion_ticks(rig))
    eps = measured_strain(block.encoder_counts[i, 0], rig.encoder, rig.true_wire)
    t = np.asarray((i + 1) * rig.tick_s, dtype=np.float64)
    return t, np.asarray(block.T_meas_C[i, 0], dtype=np.float64), eps
