"""M_s, M_f and C_M from a run's cooling branch under load (issue 11 §1; docs/joints.md).

The paper gives the heating branch only (A_s, A_f, C_A: constitutive_fit.py).
The cooling transformation is this package's choice (sim/hysteresis.py): twinned
martensite forms between M_s and M_f (the cooling law of the wire's `law`), and a
stress detwins it (Brinson 1993) from sigma_s^cr + C_M max(T - M_s, 0) to
sigma_f^cr + C_M max(T - M_s, 0). Under a load the strain of a cooling wire shows
both: it rises where the load detwins (the start of the rise is M_s + (sigma -
sigma_s^cr)/C_M above M_s, its end at M_s), and it creeps up as the twinned
martensite forms and the wire softens (E(xi), Eq. 4), which shows M_f.

The fit runs `hysteresis.respond` along the whole run (heating, then cooling,
from the straightened wire `hysteresis.STRAIGHT`, with the heating parameters as
given), so the wire's state at the start of the cooling is the model's, and
compares measured with model strain over the cooling samples only. Free: M_s,
the width M_s - M_f and C_M; sigma_s^cr and sigma_f^cr stay at their priors (one
load shows only (sigma - sigma^cr)/C_M). As in constitutive_fit, the sds are the
Jacobian covariance scaled by the residual variance and by n / n_distinct(strain)
(the encoder quantises the strain); a parameter whose sd exceeds half its value
(C_M, or the width) is fixed at its prior and said to be not identifiable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from smalab.backend.calibration.constitutive_fit import ParamEstimate, correct_lag
from smalab.backend.calibration.experiment import fresh_readings
from smalab.sim import hysteresis
from smalab.sim.params import LoadParams, WireParams

Array = NDArray[np.float64]
PARAMS = ("M_s_C", "M_f_C", "C_M_MPa_per_C")
MIN_COOLING_SAMPLES = 50
MIN_SPAN_C = 10.0  # °C a cooling branch has to span
MAX_RESIDUAL_RATIO = 5.0  # a cooling fit this much worse than the heating fit is not used


@dataclass(frozen=True)
class CoolingFit:
    params: dict[str, ParamEstimate]
    wire: WireParams  # the prior with the fitted M_s, M_f, C_M
    residual_rms: float  # strain
    n_samples: int  # cooling samples compared
    n_effective: int  # distinct strain values among them
    converged: bool


def stress_MPa(load: LoadParams, strain: Array, eps_L: float) -> Array:
    """The load's stress per sample; a spring's from the measured strain."""
    if load.kind == "constant":
        return np.full(strain.shape, load.sigma_MPa)
    return np.asarray(load.sigma_MPa + load.stiffness_MPa * (eps_L - strain))


def model_strain(T_C: Array, sigma_MPa: Array, wire: WireParams) -> Array:
    """The hysteretic wire's strain along (T, sigma), from the straightened wire."""
    state = hysteresis.STRAIGHT
    out = np.empty(T_C.shape)
    for i, (T, s) in enumerate(zip(T_C.tolist(), sigma_MPa.tolist(), strict=True)):
        e, state = hysteresis.strain_at(state, T, s, wire)
        out[i] = e
    return out


def _wire(z: Array, names: list[str], base: WireParams) -> WireParams:
    vals = dict(zip(names, z.tolist(), strict=True))
    M_s = vals.get("M_s_C", base.M_s_C)
    width = vals.pop("width_C", base.M_s_C - base.M_f_C)
    return replace(base, M_s_C=M_s, M_f_C=M_s - width, **{k: v for k, v in vals.items() if k != "M_s_C"})


def fit_cooling(
    T_C: Array,
    strain: Array,
    cooling: NDArray[np.bool_],
    load: LoadParams,
    prior: WireParams,
    *,
    max_rel_sd: float = 0.5,
) -> CoolingFit:
    """Fit M_s, M_f, C_M to the samples marked `cooling` of one run (T already lag-corrected).

    Raises ValueError where the branch cannot tell them: too few samples, or no load
    (a one-way wire keeps its shape on cooling: nothing to see).
    """
    T = np.asarray(T_C, dtype=np.float64)
    eps = np.asarray(strain, dtype=np.float64)
    if int(cooling.sum()) < MIN_COOLING_SAMPLES:
        raise ValueError(
            f"the run has {int(cooling.sum())} cooling samples; a fit needs {MIN_COOLING_SAMPLES}"
        )
    sig = stress_MPa(load, eps, prior.eps_L)
    if float(np.max(sig[cooling])) <= 0.0:
        raise ValueError(
            "the cooling branch has no load: a one-way wire keeps its shape as it cools, so its "
            "strain says nothing of M_s, M_f or C_M (give the wire a load or a spring)"
        )
    measured = eps[cooling]
    n_eff = max(int(np.unique(measured).size), 4)
    notes: dict[str, str] = {}
    free = ["M_s_C", "width_C", "C_M_MPa_per_C"]
    while True:
        names = free
        x0 = np.array([_start(n, prior) for n in names])
        scale = np.abs(x0)

        def resid(z: Array, names: list[str] = names, scale: Array = scale) -> Array:
            return np.asarray(model_strain(T, sig, _wire(z * scale, names, prior))[cooling] - measured)

        lo = np.array([{"M_s_C": -50.0, "width_C": 0.5, "C_M_MPa_per_C": 0.1}[n] for n in names]) / scale
        hi = np.array([{"M_s_C": prior.A_s_C, "width_C": 60.0, "C_M_MPa_per_C": 100.0}[n] for n in names])
        sol = least_squares(resid, x0 / scale, bounds=(lo, hi / scale), diff_step=np.full(len(names), 1e-4))
        r = sol.fun
        n, p = r.size, len(names)
        s2 = float(r @ r) / max(n - p, 1)
        J = np.asarray(sol.jac, dtype=np.float64)
        cov = np.linalg.pinv(J.T @ J) * s2 * max(1.0, n / n_eff) * np.outer(scale, scale)
        theta = sol.x * scale
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        # A parameter the strain does not depend on (a zero column: C_M below sigma_s^cr, M_f
        # where the load detwins all of it) has no finite sd; pinv would call it 0.
        norms = np.linalg.norm(J, axis=0)
        flat = norms <= 1e-9 * max(float(np.max(norms)), 1e-300)
        sd[flat] = np.inf
        bad = [
            nm
            for nm, v, s in zip(names, theta, sd, strict=True)
            if nm != "M_s_C" and not s <= max_rel_sd * abs(v)
        ]
        if not math.isfinite(float(sd[names.index("M_s_C")])):
            raise ValueError(
                f"the cooling branch ({float(np.max(T[cooling])):.1f} to {float(np.min(T[cooling])):.1f} °C) "
                "does not show M_s: the strain does not change with it"
            )
        if not bad:
            break
        for nm in bad:
            notes[nm] = (
                f"fixed at prior: not identifiable from this branch (sd > {max_rel_sd:g} of the value)"
            )
        free = [nm for nm in free if nm not in bad]
    wire = _wire(theta, names, prior)
    est: dict[str, ParamEstimate] = {}
    for nm in PARAMS:
        key = "width_C" if nm == "M_f_C" else nm
        if key in names and (nm != "M_f_C" or "M_s_C" in names):
            i = names.index(key)
            if nm == "M_f_C":  # M_f = M_s - width
                j = names.index("M_s_C")
                var = cov[i, i] + cov[j, j] - 2.0 * cov[i, j]
                est[nm] = ParamEstimate(nm, wire.M_f_C, math.sqrt(max(var, 0.0)), True, "")
            else:
                est[nm] = ParamEstimate(nm, float(getattr(wire, nm)), float(sd[i]), True, "")
        elif nm == "M_f_C":
            note = notes.get("width_C", "fixed at prior")
            est[nm] = ParamEstimate(
                nm, wire.M_f_C, 0.0, False, note.replace("fixed at prior", "M_s minus the prior width")
            )
        else:
            est[nm] = ParamEstimate(nm, float(getattr(wire, nm)), 0.0, False, notes.get(nm, "fixed at prior"))
    return CoolingFit(
        params=est,
        wire=wire,
        residual_rms=math.sqrt(float(r @ r) / n),
        n_samples=n,
        n_effective=n_eff,
        converged=bool(sol.success),
    )


def _start(name: str, prior: WireParams) -> float:
    if name == "width_C":
        return prior.M_s_C - prior.M_f_C
    return float(getattr(prior, name))


def cooling_branch(
    t_s: Array, T_true_C: Array, prior: WireParams, window_s: float = 2.0
) -> NDArray[np.bool_]:
    """The samples of the run's cooling branch: after the wire was austenite (above A_f), the
    reading falling (its 2 s least-squares slope below -0.05 °C/s) and at least 1 °C under the
    hottest so far, over a span of at least MIN_SPAN_C; all False if the run has none."""
    none = np.zeros(T_true_C.shape, dtype=np.bool_)
    hot = np.flatnonzero(T_true_C >= prior.A_f_C)
    if T_true_C.size < MIN_COOLING_SAMPLES or hot.size == 0:
        return none
    dt = float(np.median(np.diff(t_s)))
    window = min(2 * max(1, round(window_s / dt / 2)) + 1, T_true_C.size - (1 - T_true_C.size % 2))
    rate = savgol_filter(T_true_C, window, polyorder=1, deriv=1, delta=dt, mode="interp")
    after = np.arange(T_true_C.size) > hot[0]
    below = T_true_C < np.maximum.accumulate(T_true_C) - 1.0
    branch = (rate < -0.05) & after & below
    if not branch.any() or np.ptp(T_true_C[branch]) < MIN_SPAN_C:
        return none
    return np.asarray(branch)


def fit_cooling_run(
    t_s: Array, T_meas_C: Array, strain_measured: Array, load: LoadParams, lag_s: float, prior: WireParams
) -> CoolingFit | None:
    """M_s, M_f, C_M from one wire's run with an encoder, or None if the run has no cooling
    branch from austenite. The RTD lag is taken out first (T + tau dT/dt, as the heating fit)."""
    ok = np.isfinite(T_meas_C) & np.isfinite(strain_measured) & fresh_readings(t_s, T_meas_C)
    t, T, eps = t_s[ok], T_meas_C[ok], strain_measured[ok]
    if t.size < MIN_COOLING_SAMPLES:
        return None
    T_true = correct_lag(t, T, lag_s)
    cooling = cooling_branch(t, T_true, prior)
    if int(cooling.sum()) < MIN_COOLING_SAMPLES:
        return None
    return fit_cooling(T_true, eps, cooling, load, prior)


def cooling_record(
    t_s: Array,
    T_meas_C: Array,
    strain_measured: Array,
    load: LoadParams,
    lag_s: float,
    wire: WireParams,
    heating_rms: float | None = None,
    max_ratio: float = MAX_RESIDUAL_RATIO,
) -> tuple[dict[str, object] | None, WireParams, dict[str, float]]:
    """What a constitutive calibration keeps of the run's cooling branch: the record (None if
    the run has none), the wire with the fitted M_s, M_f, C_M, and their sds.

    A fit whose residual is more than `max_ratio` times the heating fit's (`heating_rms`) is
    kept in the record but not used: the wire does not cool as the hysteretic model says
    (the simulated single wire, which follows its heating curve back, gives about 90x)."""
    try:
        fit = fit_cooling_run(t_s, T_meas_C, strain_measured, load, lag_s, wire)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return (
            {"fitted": False, "reason": str(exc), "residual_rms": None, "n_samples": 0, "params": {}},
            wire,
            {},
        )
    if fit is None:
        return None, wire, {}
    params = {
        k: {"value": p.value, "sd": p.sd, "fitted": p.fitted, "note": p.note} for k, p in fit.params.items()
    }
    reason = ""
    if heating_rms is not None and fit.residual_rms > max_ratio * heating_rms:
        reason = (
            f"the cooling branch does not follow the hysteretic model: residual {fit.residual_rms:.2g} "
            f"against the heating fit's {heating_rms:.2g} (more than {max_ratio:g}x); M_s, M_f, C_M "
            "are kept at their priors"
        )
    record: dict[str, object] = {
        "fitted": not reason,
        "reason": reason,
        "residual_rms": fit.residual_rms,
        "n_samples": fit.n_samples,
        "params": params,
    }
    if reason:
        return record, wire, {}
    sds = {k: p.sd for k, p in fit.params.items() if p.fitted}
    return record, fit.wire, sds
