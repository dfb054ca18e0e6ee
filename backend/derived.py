"""The quantities derived from a row's raw readings, in one place.

The telemetry, the run table (CSV, HDF5 exports, metrics) and the 3D view all
call these, so a wire's strain means the same everywhere:

- model strain: the constitutive model's strain at the measured temperature
  and the rig's load, the model wire carrying its transformation history as
  the simulated rig's wire does (sim.hysteresis: the paper's Eqs. 3-7 with
  Brinson's split and the cooling branch; compiled, sim.hysteresis_jit). The
  history is a `ModelState` (W, 4: xi, xi_S, xi_A0, xi_M0), STRAIGHT at a
  run's start; the callers carry it from chunk to chunk;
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
from smalab.backend.calibration.heating_branch import BranchCarry, heating_branch
from smalab.sim import geometry, hysteresis, hysteresis_jit
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]


ModelState = Array  # (W, 4): each wire's xi, xi_S, xi_A0, xi_M0 (sim.hysteresis_jit's columns)


def straight(n_wires: int) -> ModelState:
    """The model wires at a run's start: straightened cold (hysteresis.STRAIGHT), as the plant's."""
    s = hysteresis.STRAIGHT
    return np.tile(np.array([s.xi, s.xi_S, s.xi_A0, s.xi_M0], dtype=np.float64), (n_wires, 1))


def model_strain(
    T_meas_C: NDArray[Any], rig: RigParams, wire: WireParams, state: ModelState | None = None
) -> tuple[Array, ModelState]:
    """The model wire's strain at each measured temperature (rows: ticks, (n, W); or one row,
    (W,)) under the rig's load, taken through the readings in order from `state` (STRAIGHT if
    None): (strain, the state after the last row). `state` is not changed. Pure."""
    T = np.asarray(T_meas_C, dtype=np.float64)
    rows = T[None, :] if T.ndim == 1 else T
    wires = np.array(straight(rows.shape[1]) if state is None else state, dtype=np.float64, copy=True)
    eps = hysteresis_jit.wire_ticks(
        np.ascontiguousarray(rows),
        wires,
        hysteresis_jit.load_vector(rig.load),
        hysteresis_jit.wire_vector(wire),
    )
    out = np.asarray(eps, dtype=np.float64)
    return (out[0] if T.ndim == 1 else out), wires


class ModelStrains:
    """The model wires' strain on the live telemetry (api.telemetry_batch, the 3D view), their
    history (model_strain) carried from batch to batch: STRAIGHT again wherever the rows' run_id
    changes (a run's start, its end), so a run's live model strain is the one its file gives."""

    def __init__(self, rig: RigParams, wire: WireParams) -> None:
        self.rig = rig
        self.wire = wire
        self._run_id: int | None = None
        self._state: ModelState | None = None

    def __call__(self, T: NDArray[Any], run_id: NDArray[Any]) -> NDArray[np.float64]:
        T = np.asarray(T, dtype=np.float64)
        ids = np.asarray(run_id)
        out = np.empty(T.shape)
        if not len(T):
            return out
        cuts = np.flatnonzero(ids[1:] != ids[:-1]) + 1
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(T)], strict=True):
            rid = int(ids[lo])
            if rid != self._run_id:
                self._run_id, self._state = rid, None  # a new run (or none): STRAIGHT
            out[lo:hi], self._state = model_strain(T[lo:hi], self.rig, self.wire, self._state)
        return out


def encoder_strain(encoder_counts: NDArray[Any], rig: RigParams, wire: WireParams) -> Array:
    """The encoder's strain (Eqs. 2, 1); NaN without an encoder."""
    return np.asarray(geometry.measured_strain(encoder_counts, rig.encoder, wire), dtype=np.float64)


def strains(
    T_meas_C: NDArray[Any],
    encoder_counts: NDArray[Any],
    rig: RigParams,
    wire: WireParams,
    state: ModelState | None = None,
) -> tuple[Array, Array, ModelState]:
    """(model strain, encoder strain, the model wires' state after the rows), as the telemetry,
    the run table and the 3D view show them; `state` as model_strain's."""
    eps, after = model_strain(T_meas_C, rig, wire, state)
    return eps, encoder_strain(encoder_counts, rig, wire), after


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


def sense_means(
    eps_mean: NDArray[Any],
    T_at_C: NDArray[Any],
    counts: NDArray[Any],
    on: NDArray[np.bool_],
    extra_sd_C: NDArray[Any],
    rig: RigParams,
    wire: WireParams,
    period_ticks: int,
    param_sd: dict[str, float] | None = None,
) -> tuple[Array, Array]:
    """(stress, its 1 sd), MPa, from the period-mean strain: force sensing's one rule, the run
    table's (`stress`) and the telemetry's (api.telemetry_batch.StressSensor). Sensed only
    where the wire is on the heating branch (calibration.heating_branch: `on`, the temperature
    to invert at, `T_at_C`, and its sd beyond the reading's noise over the period's conversions)."""
    conversions = max(1.0, period_ticks * rig.tick_s * rig.rtd.conversion_hz)
    noise_C = max(rig.rtd.noise_C, 0.01) / math.sqrt(conversions)  # the mean of a period's readings
    est = sense_stress(
        eps_mean,
        np.where(on, T_at_C, np.nan),
        wire,
        T_sd_C=np.hypot(noise_C, np.where(on, extra_sd_C, 0.0)),
        strain_sd=encoder_strain_sd(counts, rig.encoder, wire),  # quantisation: not reduced
        param_sd=param_sd,
        on_branch=on,
    )
    return est.sigma_MPa, est.sigma_sd_MPa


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
    NaN (not sensed) outside the transformation and off the heating branch the inversion
    assumes (heating_branch: the model wire from STRAIGHT at the run's start through the
    period means). One solve per period, not per tick: 100 times fewer at P = 200 ms."""
    n = len(T_meas_C)
    per = max(1, period_ticks)
    eps = block_means(encoder_strain(encoder_counts, rig, wire), per)
    T = block_means(T_meas_C, per)
    counts = np.asarray(encoder_counts)
    P_s = per * rig.tick_s
    on, T_at, extra, _ = heating_branch(T, P_s, P_s, BranchCarry.straight(T.shape[1]), rig, wire)
    sigma, sd = sense_means(eps, T_at, counts[::per], on, extra, rig, wire, per, param_sd)
    return np.repeat(sigma, per, axis=0)[:n], np.repeat(sd, per, axis=0)[:n]
