"""Force sensing: the stress on the wire from measured strain and temperature (Eq. 3 solved for sigma).

sigma = sim.constitutive.stress_for_strain(eps, T, wire) (MPa, outer fibre), with a
standard uncertainty propagated by central finite differences (vectorised over the
samples, cheap enough for 500 Hz telemetry in batches of ~50):

    sd^2 = (dsigma/dT sd_T)^2 + (dsigma/deps sd_eps)^2 + sum_p (dsigma/dp sd_p)^2

(parameter correlations ignored). The strain is stress-sensitive through the
transformation: d eps / d sigma = eps_L dxi/dsigma + elastic term, with dxi/dsigma =
-dxi/dT / C_A. Outside the transformation (xi clipped at 1 below A_s + sigma / C_A,
xi ~ 0 well above A_f) only the elastic term 1/E remains (~2e-5 per MPa): the answer
then rests on absolute strain to 1e-5 and on eps_L and E, so those samples are flagged
`sensed = False` and get NaN for sigma and its sd rather than a made-up number
(`sigma_raw_MPa` keeps the model's root for diagnostics).

Average over whole PWM periods first (`period_means`): the strain follows the wire's
true temperature, whose PWM ripple (~0.1 °C at P = 200 ms) the lagged RTD barely sees;
per sample that is ~3 MPa of error at C_A = 30 MPa/°C, which no sd here accounts for.
Also compensate the RTD lag on a ramp (constitutive_fit.correct_lag): a lag of r tau
°C is r tau C_A MPa (0.2 °C/s -> ~1.8 MPa).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smalab.sim import constitutive, geometry
from smalab.sim.params import EncoderParams, WireParams

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ForceEstimate:
    """Per-sample stress estimate (MPa); arrays have the shape of the inputs."""

    sigma_MPa: Array  # NaN where not sensed
    sigma_sd_MPa: Array  # total 1 sd, NaN where not sensed
    sd_from_T_MPa: Array  # the temperature's share
    sd_from_strain_MPa: Array  # the strain's share (encoder quantisation)
    sd_from_params_MPa: Array  # the model parameters' share (0 if none given)
    sensed: NDArray[np.bool_]  # inside the transformation: strain depends on stress
    xi: Array  # martensite fraction at (T, sigma_raw)
    sigma_raw_MPa: Array  # the model's root everywhere (clipped to +-5 GPa)


def period_means(values: ArrayLike, samples_per_period: int) -> Array:
    """Means over consecutive whole periods (a trailing partial period is dropped)."""
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[0] // samples_per_period * samples_per_period
    return np.asarray(v[:n].reshape(-1, samples_per_period, *v.shape[1:]).mean(axis=1))


def encoder_strain_sd(counts: ArrayLike, enc: EncoderParams, wire: WireParams) -> Array:
    """Strain sd from the encoder's quantisation: |d eps / d count| / sqrt(12) at each count."""
    c = np.asarray(counts, dtype=np.float64)
    up = geometry.measured_strain(c + 0.5, enc, wire)
    dn = geometry.measured_strain(c - 0.5, enc, wire)
    return np.asarray(np.abs(up - dn) / math.sqrt(12.0))


def sense_stress(
    strain: ArrayLike,
    T_C: ArrayLike,
    wire: WireParams,
    *,
    T_sd_C: float | ArrayLike = 0.02,
    strain_sd: float | ArrayLike = 1e-5,
    param_sd: dict[str, float] | None = None,
    xi_band: tuple[float, float] = (0.02, 0.98),
    on_branch: ArrayLike | None = None,
    dT_C: float = 0.05,
    deps: float = 2e-6,
) -> ForceEstimate:
    """Stress (MPa) from strain (1) and temperature (°C) with its propagated 1 sd.

    T_sd_C: the temperature's sd (°C; RTD noise 0.02 by default; add any lag offset).
    strain_sd: the strain's sd (`encoder_strain_sd` gives the quantisation part, ~9e-6).
    param_sd: sds of WireParams fields (e.g. from ConstitutiveFit), by field name.
    xi_band: samples whose xi lies outside it are not sensed (see the module doc).
    on_branch: where the wire is on the branch the inversion assumes (heating_branch; None:
    everywhere, the wire heated monotonically from straight); elsewhere not sensed.
    """
    e = np.asarray(strain, dtype=np.float64)
    T = np.broadcast_to(np.asarray(T_C, dtype=np.float64), e.shape)
    sdT = np.broadcast_to(np.asarray(T_sd_C, dtype=np.float64), e.shape)
    sde = np.broadcast_to(np.asarray(strain_sd, dtype=np.float64), e.shape)

    def solve(eps: Array, temp: Array, w: WireParams) -> Array:
        return constitutive.stress_for_strain(eps, temp, w)

    # The value and the four points of its two derivatives in one stacked solve: the same
    # arithmetic per element, a fifth of the numpy calls (the telemetry runs this ~50 times a second).
    both = solve(np.stack([e, e, e, e + deps, e - deps]), np.stack([T, T + dT_C, T - dT_C, T, T]), wire)
    sigma = both[0]
    dsdT = (both[1] - both[2]) / (2 * dT_C)
    dsde = (both[3] - both[4]) / (2 * deps)
    var_T = (dsdT * sdT) ** 2
    var_e = (dsde * sde) ** 2
    var_p = np.zeros(e.shape)
    for name, sd in (param_sd or {}).items():
        if not (math.isfinite(sd) and sd > 0):
            continue
        v = float(getattr(wire, name))
        sides: list[WireParams] = []
        for val in (v + sd, v - sd):
            try:
                sides.append(replace(wire, **{name: val}))  # type: ignore[arg-type]
            except ValueError:  # e.g. A_s pushed past A_f: fall back to one side
                sides.append(wire)
        span = 2.0 if sides[0] is not wire and sides[1] is not wire else 1.0
        var_p += ((solve(e, T, sides[0]) - solve(e, T, sides[1])) / span) ** 2
    xi = constitutive.martensite_fraction(T, sigma, wire)
    sensed = (
        (xi > xi_band[0])
        & (xi < xi_band[1])
        & (np.abs(sigma) < 4990.0)
        & np.isfinite(dsdT)
        & np.isfinite(dsde)
    )
    if on_branch is not None:
        sensed &= np.broadcast_to(np.asarray(on_branch, dtype=np.bool_), e.shape)
    total = np.sqrt(var_T + var_e + var_p)
    nan = np.full(e.shape, np.nan)
    return ForceEstimate(
        sigma_MPa=np.where(sensed, sigma, nan),
        sigma_sd_MPa=np.where(sensed, total, nan),
        sd_from_T_MPa=np.where(sensed, np.sqrt(var_T), nan),
        sd_from_strain_MPa=np.where(sensed, np.sqrt(var_e), nan),
        sd_from_params_MPa=np.where(sensed, np.sqrt(var_p), nan),
        sensed=np.asarray(sensed, dtype=np.bool_),
        xi=np.asarray(xi, dtype=np.float64),
        sigma_raw_MPa=np.asarray(sigma, dtype=np.float64),
    )
