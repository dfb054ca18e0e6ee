"""The quantities derived from a row's raw readings, in one place.

The telemetry, the run table (CSV, HDF5 exports, metrics) and the 3D view all
call these, so a wire's strain means the same everywhere:

- model strain: the constitutive model's strain at the measured temperature
  and the rig's load (sim.constitutive, Eqs. 3-6);
- encoder strain: the strain the encoder's angle implies (Eq. 2, then Eq. 1);
- stress: force sensing (backend.calibration.force) inverts the two above,
  on their means over the last PWM period (api.telemetry.StressSensor live,
  `stress` here for a whole run's file).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.calibration.force import encoder_strain_sd, sense_stress
from smalab.sim import constitutive, geometry
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]


def model_strain(T_meas_C: NDArray[Any], rig: RigParams, wire: WireParams) -> Array:
    """The constitutive model's strain at the measured temperature, at the rig's load."""
    return np.asarray(constitutive.strain(T_meas_C, rig.load.sigma_MPa, wire), dtype=np.float64)


def encoder_strain(encoder_counts: NDArray[Any], rig: RigParams, wire: WireParams) -> Array:
    """The encoder's strain (Eqs. 2, 1); NaN without an encoder."""
    return np.asarray(geometry.measured_strain(encoder_counts, rig.encoder, wire), dtype=np.float64)


def strains(
    T_meas_C: NDArray[Any], encoder_counts: NDArray[Any], rig: RigParams, wire: WireParams
) -> tuple[Array, Array]:
    """(model strain, encoder strain), as the telemetry, the run table and the 3D view show them."""
    return model_strain(T_meas_C, rig, wire), encoder_strain(encoder_counts, rig, wire)


def trailing_mean(x: NDArray[Any], n: int) -> Array:
    """Each sample's mean over its last n samples along axis 0 (fewer at the start; NaN left
    out), as api.telemetry.MovingMean gives it batch by batch."""
    v = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(v)
    zero = np.zeros((1, *v.shape[1:]))
    csum = np.concatenate([zero, np.cumsum(np.where(ok, v, 0.0), axis=0)])
    ccount = np.concatenate([zero, np.cumsum(ok, axis=0)])
    k = np.arange(len(v))
    lo = np.maximum(k + 1 - max(1, n), 0)
    count = ccount[k + 1] - ccount[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (csum[k + 1] - csum[lo]) / count
    return np.asarray(np.where(count > 0, mean, np.nan), dtype=np.float64)


def stress(
    T_meas_C: NDArray[Any],
    encoder_counts: NDArray[Any],
    rig: RigParams,
    wire: WireParams,
    period_ticks: int,
    param_sd: dict[str, float] | None = None,
) -> tuple[Array, Array]:
    """(stress, its 1 sd), MPa, per tick: Eq. 3 solved for sigma at the encoder strain and the
    temperature averaged over the last PWM period, as the telemetry's StressSensor does;
    NaN outside the transformation (not sensed)."""
    eps = trailing_mean(encoder_strain(encoder_counts, rig, wire), period_ticks)
    T = trailing_mean(T_meas_C, period_ticks)
    conversions = max(1.0, period_ticks * rig.tick_s * rig.rtd.conversion_hz)
    est = sense_stress(
        eps,
        T,
        wire,
        T_sd_C=max(rig.rtd.noise_C, 0.01) / math.sqrt(conversions),  # the mean of a period's readings
        strain_sd=encoder_strain_sd(encoder_counts, rig.encoder, wire),  # quantisation: not reduced
        param_sd=param_sd,
    )
    return est.sigma_MPa, est.sigma_sd_MPa
