"""Headless runs: a trajectory on the simulated rig, as fast as the machine allows.

Once per PWM period each wire's controller reads its RTD and decides a width;
the widths are laid one after another in the period (backend.control.schedule)
and the rig is advanced by that period's ticks in one block.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from backend import metrics
from backend.control.controllers import ControllerName, PlantKnowledge, make_controller
from backend.control.schedule import lay_windows
from backend.trajectories import RigLimits, Sampled
from sim import constitutive, geometry
from sim.params import RigParams, WireParams
from sim.rig import Block, SimRig

Array = NDArray[np.float64]

CSV_COLUMNS = (
    "t_s",
    "T_ref_C",
    "T_meas_C",
    "T_true_C",
    "width_ms",
    "switch",
    "strain_model",
    "strain_measured",
    "strain_true",
    "encoder_counts",
)


@dataclass(frozen=True)
class RunSetup:
    """How to run: the rig as it is, and what the controller believes of it."""

    rig: RigParams = field(default_factory=RigParams)
    model_wire: WireParams = field(default_factory=WireParams)
    controller: ControllerName = "paper"
    period_ms: float = 200.0
    seed: int = 0
    max_temperature_C: float = 90.0
    preheat: bool = False  # hold the first value until reached, then start the clock
    settle_s: float = 10.0  # after the preheat reaches the first value, s
    preheat_max_s: float = 600.0  # give up a preheat that takes longer, s

    def limits(self) -> RigLimits:
        return RigLimits(
            ambient_C=self.rig.ambient_C,
            max_temperature_C=self.max_temperature_C,
            a2_per_s=self.rig.thermal.a2_per_s,
            period_ms=self.period_ms,
            wire=self.model_wire,
            sigma_MPa=self.rig.load.sigma_MPa,
        )

    def plant_knowledge(self) -> PlantKnowledge:
        return PlantKnowledge(
            ambient_C=self.rig.ambient_C,
            current_A=self.rig.current_A,
            period_ms=self.period_ms,
            sensor_lag_s=self.rig.rtd.lag_s,
            thermal=self.rig.thermal,
        )


@dataclass(frozen=True)
class RunResult:
    """Per-tick arrays, shape (n,) for t_s and (n, W) for the rest."""

    t_s: Array  # run time of each tick's start, s
    t_start_s: float  # run time at which the trajectory's clock started (after preheat), s
    T_ref_C: Array
    T_meas_C: Array
    T_true_C: Array
    width_ms: Array
    switch: NDArray[np.bool_]
    strain_model: Array
    strain_measured: Array
    strain_true: Array
    encoder_counts: NDArray[np.int64]
    metrics: tuple[metrics.Metrics, ...]
    warnings: tuple[str, ...]


def period_ticks(period_ms: float, tick_s: float) -> int:
    ticks = period_ms / (tick_s * 1000.0)
    if abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
        raise ValueError(f"period {period_ms} ms is not a whole number of {tick_s * 1000:g} ms ticks")
    return round(ticks)


def run(refs: list[Sampled], setup: RunSetup) -> RunResult:
    """Run one sampled trajectory per wire on a fresh simulated rig.

    With setup.preheat, the trajectories' clock stands at 0 (each wire held at
    its first value) until every wire's reading has reached its first value
    and then `settle_s` more; the figures count from then on.
    """
    rig_params = setup.rig
    if len(refs) != rig_params.n_wires:
        raise ValueError(f"{len(refs)} trajectories for {rig_params.n_wires} wires")
    rig = SimRig(rig_params, setup.seed)
    dt = rig_params.tick_s
    per = period_ticks(setup.period_ms, dt)
    P_s = per * dt
    duration = max(r.duration_s for r in refs)
    W = rig_params.n_wires
    controllers = [make_controller(setup.controller, r, setup.plant_knowledge()) for r in refs]

    preheating = setup.preheat and any(r.open_loop_width_ms is None for r in refs)
    reached = [r.open_loop_width_ms is not None for r in refs]
    settle_left = setup.settle_s
    t_start = 0.0 if not preheating else math.nan
    blocks: list[tuple[NDArray[np.bool_], Block]] = []
    k = 0
    while True:
        t0 = k * P_s
        if preheating:
            if t0 >= setup.preheat_max_s:
                raise ValueError(f"preheat did not reach the first value within {setup.preheat_max_s:g} s")
            t_traj = 0.0
        else:
            t_traj = t0 - t_start
            if t_traj >= duration - 1e-9:
                break
        reading = rig.reading_C
        widths = [
            c.decide(t_traj, float(reading[w])) if t_traj < refs[w].duration_s else 0.0
            for w, c in enumerate(controllers)
        ]
        sw = lay_windows(widths, per, dt * 1000.0)
        block = rig.step(sw)
        blocks.append((sw, block))
        k += 1
        if preheating:
            for w, r in enumerate(refs):
                if not reached[w]:
                    start_value = float(r.T_C[0])
                    reached[w] = bool(np.any(block.T_meas_C[:, w] >= start_value))
            if all(reached):
                settle_left -= P_s
                if settle_left <= 1e-9:
                    preheating = False
                    t_start = k * P_s

    sw_all = np.concatenate([b[0] for b in blocks])
    T_meas = np.concatenate([b[1].T_meas_C for b in blocks])
    T_true = np.concatenate([b[1].T_true_C for b in blocks])
    strain_true = np.concatenate([b[1].strain_true for b in blocks])
    counts = np.concatenate([b[1].encoder_counts for b in blocks])
    width = np.repeat(sw_all.reshape(-1, per, W).sum(axis=1) * dt * 1000.0, per, axis=0)
    start_tick = round(t_start / dt)
    n_ticks = min(len(sw_all), start_tick + math.ceil(duration / dt - 1e-9))
    sl = slice(0, n_ticks)
    t = np.arange(n_ticks, dtype=np.float64) * dt
    t_traj_all = t - t_start
    T_ref = np.empty((n_ticks, W))
    for w, r in enumerate(refs):
        T_ref[:, w] = r.reference_at(np.maximum(t_traj_all, 0.0)) if len(r.T_C) else np.nan
    strain_model = constitutive.strain(T_meas[sl], rig_params.load.sigma_MPa, setup.model_wire)
    strain_meas = geometry.measured_strain(counts[sl], rig_params.encoder, setup.model_wire)
    on = slice(start_tick, n_ticks)
    ms = tuple(
        metrics.compute(
            refs[w].kind,
            t_traj_all[on],
            T_ref[on, w],
            T_meas[on, w],
            T_true[on, w],
            strain_model[on, w],
            strain_meas[on, w],
            refs[w].t_s,
            dt,
        )
        for w in range(W)
    )
    warnings = tuple(wn for r in refs for wn in r.warnings)
    if rig_params.rtd.noise_C == 0:
        warnings += ("RTD noise is off (noise_C = 0): figures are better than any real rig's",)
    return RunResult(
        t_s=t,
        t_start_s=t_start,
        T_ref_C=T_ref,
        T_meas_C=T_meas[sl],
        T_true_C=T_true[sl],
        width_ms=width[sl],
        switch=sw_all[sl],
        strain_model=strain_model,
        strain_measured=strain_meas,
        strain_true=strain_true[sl],
        encoder_counts=counts[sl],
        metrics=ms,
        warnings=warnings,
    )


def write_csv(result: RunResult, path: Path) -> None:
    """One row per tick; wires after the first get columns suffixed _1, _2, ..."""
    W = result.T_meas_C.shape[1]
    per_wire = CSV_COLUMNS[1:]
    header = ["t_s"] + [c if w == 0 else f"{c}_{w}" for w in range(W) for c in per_wire]
    columns: list[Array] = [result.t_s]
    for w in range(W):
        columns += [
            result.T_ref_C[:, w],
            result.T_meas_C[:, w],
            result.T_true_C[:, w],
            result.width_ms[:, w],
            result.switch[:, w].astype(np.float64),
            result.strain_model[:, w],
            result.strain_measured[:, w],
            result.strain_true[:, w],
            result.encoder_counts[:, w].astype(np.float64),
        ]
    data = np.column_stack(columns)
    fmt = ["%.3f"] + ["%.4f", "%.4f", "%.4f", "%.0f", "%.0f", "%.7f", "%.7f", "%.7f", "%.0f"] * W
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
    with path.open("a") as fh:
        np.savetxt(fh, data, delimiter=",", fmt=fmt)
