"""The quantities derived from a row's raw readings, in one place.

The telemetry, the run table (CSV, HDF5 exports, metrics) and the 3D view all
call these, so a wire's strain means the same everywhere:

- model strain: the constitutive model's strain at the measured temperature
  and the rig's load (sim.constitutive, Eqs. 3-6);
- encoder strain: the strain the encoder's angle implies (Eq. 2, then Eq. 1);
- stress: force sensing (backend.calibration.force) inverts the two above,
  on their means over a PWM period (api.telemetry_batch.StressSensor live, over
  the last period; `stress` here for a whole run's file, period by period).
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


def block_means(x: NDArray[Any], n: int) -> Array:
    """Means over consecutive blocks of n samples along axis 0 (the last block as long as
    what is left); NaN samples are left out."""
    v = np.asarray(x, dtype=np.float64)
    n = max(1, n)
    starts = np.arange(0, len(v), n)
    ok = np.isfinite(v)
    sums = np.add.reduceat(np.where(ok, v, 0.0), starts, axis=0) if len(v) else v[:0]
    counts = np.add.reduceat(ok.astype(np.float64), starts, axis=0) if len(v) else v[:0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(np.where(counts > 0, sums / counts, np.nan), dtype=np.float64)


def stress(
    T_meas_C: NDArray[Any],
    encoder_counts: NDArray[Any],
    rig: RigParams,
    wire: WireParams,
    period_ticks: int,
    param_sd: dict[str, float] | None = None,
) -> tuple[Array, Array]:
    """(stress, its 1 sd), MPa, per tick, for a whole run: Eq. 3 solved for sigma at the
    encoder strain and temperature averaged over each PWM period (the telemetry's
    StressSensor averages the same way, over the last period), held over the period's ticks;
    NaN outside the transformation (not sensed). One solve per period, not per tick: 100
    times fewer at P = 200 ms."""
    n = len(T_meas_C)
    per = max(1, period_ticks)
    eps = block_means(encoder_strain(encoder_counts, rig, wire), per)
    T = block_means(T_meas_C, per)
    counts = np.asarray(encoder_counts)
    conversions = max(1.0, per * rig.tick_s * rig.rtd.conversion_hz)
    est = sense_stress(
        eps,
        T,
        wire,
        T_sd_C=max(rig.rtd.noise_C, 0.01) / math.sqrt(conversions),  # the mean of a period's readings
        strain_sd=encoder_strain_sd(counts[::per], rig.encoder, wire),  # quantisation: not reduced
        param_sd=param_sd,
    )
    return np.repeat(est.sigma_MPa, per, axis=0)[:n], np.repeat(est.sigma_sd_MPa, per, axis=0)[:n]
