"""A telemetry batch as its WebSocket message: every tick's samples per wire, the derived
strains, and force sensing's stress (section 1) carried from batch to batch."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend import derived
from smalab.backend.api.ws_messages import TelemetryMessage
from smalab.backend.calibration.heating_branch import HeatingBranch
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED
from smalab.sim.params import RigParams, WireParams


def _per_wire(a: NDArray[Any]) -> list[list[Any]]:
    return [_clean(a[:, w]) for w in range(a.shape[1])]


def _clean(a: NDArray[Any]) -> list[Any]:
    values: list[Any] = a.tolist()
    if a.dtype.kind == "f":
        return [None if (isinstance(v, float) and math.isnan(v)) else v for v in values]
    return values


@dataclass(frozen=True)
class Sensing:
    """What force sensing inverts: the wire model and its parameters' sds."""

    wire: WireParams
    param_sd: dict[str, float] = field(default_factory=dict)


class MovingMean:
    """The mean of each column over its last n samples, carried across batches.

    Force sensing inverts the strain and the temperature averaged over one PWM
    period: the true temperature ripples with the PWM (about 0.1 °C), the
    strain follows it, the lagged RTD does not, and per tick that is about
    3 MPa of error no sd would cover. NaN samples are left out of the mean.
    """

    def __init__(self, n: int) -> None:
        self.n = max(1, n)
        self._tail: NDArray[np.float64] | None = None

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=np.float64)
        tail = self._tail if self._tail is not None and self._tail.shape[1:] == x.shape[1:] else x[:0]
        full = np.concatenate([tail, x])
        ok = np.isfinite(full)
        csum = np.concatenate([np.zeros((1, *full.shape[1:])), np.cumsum(np.where(ok, full, 0.0), axis=0)])
        ccount = np.concatenate([np.zeros((1, *full.shape[1:])), np.cumsum(ok, axis=0)])
        k = np.arange(len(tail), len(full))
        lo = np.maximum(k + 1 - self.n, 0)
        count = ccount[k + 1] - ccount[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = (csum[k + 1] - csum[lo]) / count
        self._tail = full[max(len(full) - (self.n - 1), 0) :] if self.n > 1 else full[:0]
        return np.where(count > 0, mean, np.nan)


@dataclass
class StressSensor:
    """Section 1's force sensing on the telemetry: per tick, the stress (MPa) that
    the period-mean encoder strain and temperature imply, and its 1 sd; NaN off the
    heating branch (derived.sense_means, the run table's rule). The wire's history
    (HeatingBranch) starts at a run's start; `from_start`: the first rows are one.

    The period means restart where the rows' run_id changes, and a tick is sensed only once
    its period holds `period_ticks` rows of its own run (the run table's first block is the
    run's first period): a mean over the run before's rows and this run's, inverted on this
    run's fresh branch, read 130.6 MPa with an sd of 1.3 under 140 MPa (a run queued behind
    another; tests/unit/test_stress_branch.py has the case)."""

    rig: RigParams
    period_ticks: int
    from_start: bool = True
    _T: MovingMean = field(init=False)
    _eps: MovingMean = field(init=False)
    branch: HeatingBranch = field(init=False)
    _run_id: int | None = field(init=False, default=None)
    _rows: int = field(init=False, default=0)  # the current run's rows the means hold (to a period)

    def __post_init__(self) -> None:
        self._T = MovingMean(self.period_ticks)
        self._eps = MovingMean(self.period_ticks)
        P_s = self.period_ticks * self.rig.tick_s
        self.branch = HeatingBranch(self.rig, self.rig.tick_s, P_s, self.from_start)

    def __call__(
        self,
        T: NDArray[np.float64],
        counts: NDArray[Any],
        sensing: Sensing,
        run_id: NDArray[Any] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """run_id: the rows' (None: all one run)."""
        ids = np.ones(len(T), dtype=np.int64) if run_id is None else np.asarray(run_id)
        strain = derived.encoder_strain(counts, self.rig, sensing.wire)
        T_mean, eps, full = self._period_means(np.asarray(T, dtype=np.float64), strain, ids)
        on, T_at, extra = self.branch(np.where(full[:, None], T_mean, np.nan), ids, sensing.wire)
        return derived.sense_means(
            eps, T_at, counts, on, extra, self.rig, sensing.wire, self.period_ticks, sensing.param_sd or None
        )

    def follow(self, T: NDArray[np.float64], run_id: NDArray[Any], wire: WireParams) -> None:
        """The wires' history through rows nobody is shown (no clients): the temperature's
        period means and the heating branch, no solve (the strain's means restart when shown)."""
        ids = np.asarray(run_id)
        T_mean, _, full = self._period_means(np.asarray(T, dtype=np.float64), None, ids)
        self.branch(np.where(full[:, None], T_mean, np.nan), ids, wire)

    def _period_means(
        self, T: NDArray[np.float64], strain: NDArray[np.float64] | None, ids: NDArray[Any]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """(the temperature's and the strain's means over each row's last period within its
        run; whether that period is full of the run's rows). Both means restart where the
        run_id changes (strain None: the strain's is not taken; the telemetry makes a new
        sensor before it shows rows again)."""
        T_mean = np.full(T.shape, np.nan)
        eps = np.full(T.shape, np.nan)
        full = np.zeros(len(T), dtype=np.bool_)
        cuts = np.flatnonzero(ids[1:] != ids[:-1]) + 1
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(T)], strict=True):
            if hi <= lo:
                continue
            rid = int(ids[lo])
            if rid != self._run_id:
                self._run_id, self._rows = rid, 0
                self._T, self._eps = MovingMean(self.period_ticks), MovingMean(self.period_ticks)
            T_mean[lo:hi] = self._T(T[lo:hi])
            if strain is not None:
                eps[lo:hi] = self._eps(strain[lo:hi])
            full[lo:hi] = self._rows + np.arange(1, hi - lo + 1) >= self.period_ticks
            self._rows = min(self._rows + hi - lo, self.period_ticks)
        return T_mean, eps, full


def telemetry_message(
    rows: NDArray[np.void],
    rig: RigParams,
    wire: WireParams,
    sensing: Sensing | None = None,
    sensor: StressSensor | None = None,
    model: derived.ModelStrains | None = None,
) -> TelemetryMessage:
    flags = rows["flags"]
    T = rows["T_meas_C"]
    sensor = sensor or StressSensor(rig, 1)
    sigma, sigma_sd = sensor(T, rows["encoder_counts"], sensing or Sensing(wire), rows["run_id"])
    model = model or derived.ModelStrains(rig, wire)
    strain_model = model(T, rows["run_id"])
    strain_measured = derived.encoder_strain(rows["encoder_counts"], rig, wire)
    return TelemetryMessage.model_construct(
        type="telemetry",
        n_wires=rig.n_wires,
        tick_s=rig.tick_s,
        tick=rows["tick"].tolist(),
        t_s=rows["t_s"].tolist(),
        wall_s=rows["wall_s"].tolist(),
        run_id=rows["run_id"].tolist(),
        t_traj_s=_clean(rows["t_traj_s"]),
        lateness_us=rows["lateness_us"].astype(np.float64).tolist(),
        running=((flags & RUNNING) != 0).tolist(),
        preheating=((flags & PREHEATING) != 0).tolist(),
        tripped=((flags & TRIPPED) != 0).tolist(),
        T_meas_C=_per_wire(T),
        T_true_C=_per_wire(rows["T_true_C"]),
        T_ref_C=_per_wire(rows["T_ref_C"]),
        width_ms=_per_wire(rows["width_ms"].astype(np.float64)),
        switch=_per_wire(rows["switch"]),
        strain_model=_per_wire(strain_model),
        strain_measured=_per_wire(strain_measured),
        stress_MPa=_per_wire(sigma),
        stress_sd_MPa=_per_wire(sigma_sd),
        dropped=0,
    )
