"""A run's per-tick table: what headless runs return, the loop records, and
the CSV and HDF5 exports hold. Derived columns (the model's and the
encoder's strain) come from backend.derived, once, from the raw ones. Each
wire has its own program: a wire held off (no trajectory) has no reference
(T_ref_C NaN) and figures of kind "off" (no errors, only its maximum)."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from smalab.backend import derived, metrics
from smalab.backend.trajectories import Sampled
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]

# Per-wire columns, in CSV order; wires after the first get the suffix _1, _2, ...
WIRE_COLUMNS = (
    "T_ref_C",
    "T_meas_C",
    "T_true_C",
    "width_ms",
    "switch",
    "strain_model",
    "strain_measured",
    "encoder_counts",
)
CSV_FORMATS = {
    "T_ref_C": "%.4f",
    "T_meas_C": "%.4f",
    "T_true_C": "%.4f",
    "width_ms": "%.0f",
    "switch": "%.0f",
    "strain_model": "%.7f",
    "strain_measured": "%.7f",
    "encoder_counts": "%.0f",
}

JOINT_FORMATS = {"joint_counts": "%.0f", "angle_deg": "%.3f", "angle_ref_deg": "%.3f"}


@dataclass(frozen=True)
class RunTable:
    t_s: Array  # run time at each tick's start, s
    t_traj_s: Array  # the trajectory's clock, s (negative while preheating)
    T_ref_C: Array  # (n, W)
    T_meas_C: Array
    T_true_C: Array  # the simulated rig's truth; NaN on hardware
    width_ms: Array  # the period's pulse width in force at that tick
    switch: NDArray[np.bool_]
    strain_model: Array  # the model wire's strain at T_meas, through the run's readings in order
    strain_measured: Array  # the encoder's strain (Eqs. 2, 1); NaN without one
    encoder_counts: NDArray[np.int64]
    tick_s: float
    # A rig with joints: (n, joints) columns by name (backend/instrument/joint_tables.py), after
    # the wires' in the CSV as NAME_jK.
    joints: dict[str, Array] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        *,
        t_s: Array,
        start_s: float,
        refs: Sequence[Sampled | None],
        switch: NDArray[np.bool_],
        T_meas_C: Array,
        T_true_C: Array,
        encoder_counts: NDArray[np.int64],
        period_ticks: int,
        rig: RigParams,
        model_wire: WireParams,
        width_ms: Array | None = None,
        T_ref_C: Array | None = None,
    ) -> RunTable:
        n, W = switch.shape
        dt = rig.tick_s
        t_traj = t_s - start_s
        if T_ref_C is None:
            T_ref_C = np.full((n, W), np.nan)
            for w, r in enumerate(refs):
                if r is not None and len(r.T_C):
                    # + 1e-9 s: a tick's time is a float sum that can land a hair
                    # before a sample's start; it belongs to that sample.
                    T_ref_C[:, w] = r.reference_at(np.maximum(t_traj, 0.0) + 1e-9)
        if width_ms is None:
            full = (n // period_ticks) * period_ticks
            per_period = switch[:full].reshape(-1, period_ticks, W).sum(axis=1) * dt * 1000.0
            width_ms = np.zeros((n, W))
            width_ms[:full] = np.repeat(per_period, period_ticks, axis=0)
            if full < n:
                width_ms[full:] = switch[full:].sum(axis=0) * dt * 1000.0
        # The model wire through the whole run's readings from STRAIGHT (its history, as the plant's).
        strain_model, strain_measured, _ = derived.strains(T_meas_C, encoder_counts, rig, model_wire)
        return cls(
            t_s=t_s,
            t_traj_s=t_traj,
            T_ref_C=T_ref_C,
            T_meas_C=T_meas_C,
            T_true_C=T_true_C,
            width_ms=width_ms,
            switch=switch,
            strain_model=strain_model,
            strain_measured=strain_measured,
            encoder_counts=encoder_counts,
            tick_s=dt,
        )

    @property
    def n_wires(self) -> int:
        return int(self.T_meas_C.shape[1])

    def metrics(self, refs: Sequence[Sampled | None]) -> tuple[metrics.Metrics, ...]:
        """The paper's figures per wire, over the trajectory's own time."""
        out = []
        for w, r in enumerate(refs):
            if r is None:
                out.append(metrics.held_off(self.T_true_C[:, w], self.T_meas_C[:, w]))
                continue
            on = (self.t_traj_s >= -1e-9) & (self.t_traj_s < r.duration_s - 1e-9)
            on &= np.isfinite(self.T_ref_C[:, w])  # a joint run's planned program: only where it heats
            out.append(
                metrics.compute(
                    r.kind,
                    self.t_traj_s[on],
                    self.T_ref_C[on, w],
                    self.T_meas_C[on, w],
                    self.T_true_C[on, w],
                    self.strain_model[on, w],
                    self.strain_measured[on, w],
                    r.t_s,
                    self.tick_s,
                )
            )
        return tuple(out)

    def header(self) -> list[str]:
        return (
            ["t_s", "t_traj_s"]
            + [c if w == 0 else f"{c}_{w}" for w in range(self.n_wires) for c in WIRE_COLUMNS]
            + [f"{c}_j{k}" for c, v in self.joints.items() for k in range(v.shape[1])]
        )

    def write_csv(self, fh: TextIO) -> None:
        """One row per tick."""
        csv.writer(fh).writerow(self.header())
        cols: list[Array] = [self.t_s, self.t_traj_s]
        fmt = ["%.3f", "%.3f"]
        for w in range(self.n_wires):
            for c in WIRE_COLUMNS:
                cols.append(np.asarray(getattr(self, c)[:, w], dtype=np.float64))
                fmt.append(CSV_FORMATS[c])
        for c, v in self.joints.items():
            for k in range(v.shape[1]):
                cols.append(np.asarray(v[:, k], dtype=np.float64))
                fmt.append(JOINT_FORMATS.get(c, "%.4f"))
        if len(self.t_s):
            np.savetxt(fh, np.column_stack(cols), delimiter=",", fmt=fmt)

    def save_csv(self, path: Path) -> None:
        with path.open("w", newline="") as fh:
            self.write_csv(fh)

    def csv_text(self) -> str:
        buf = io.StringIO()
        self.write_csv(buf)
        return buf.getvalue()
