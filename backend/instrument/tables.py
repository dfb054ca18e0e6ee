"""Run files read back as tables: the CSV export, the figures, the fits and replays."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend import derived
from smalab.backend.errors import NotFound
from smalab.backend.instrument import joint_tables
from smalab.backend.instrument.programs import refs_from_attrs
from smalab.backend.runtable import RunTable
from smalab.backend.storage import runfile
from smalab.backend.storage.index_rows import RunRow
from smalab.backend.trajectories import RigLimits, Sampled
from smalab.sim.params import RigParams, WireParams


def decode(value: Any) -> Any:
    """An attribute stored as JSON text, decoded."""
    return json.loads(value) if isinstance(value, str) else value


class RunTables:
    def __init__(self, rig: RigParams, model_wire: WireParams, limits: RigLimits, period_ticks: int) -> None:
        self.rig = rig
        self.model_wire = model_wire
        self.limits = limits
        self.per = period_ticks

    def run_table(self, run: RunRow) -> RunTable:
        """The run's per-tick table, from its file."""
        path = Path(run.path)
        if not path.exists():
            raise NotFound(f"run {run.id} has no data yet")
        return self.file_table(path)[0]

    def file_table(
        self, path: Path, start_s: float | None = None
    ) -> tuple[RunTable, tuple[Sampled | None, ...]]:
        """A run file as its table, with the references it carries (each wire's own copy)."""
        attrs, cols, _ = runfile.read(path)
        refs = refs_from_attrs(attrs, self.rig.n_wires, self.limits, decode)
        start = start_s if start_s is not None else float(attrs.get("start_s", math.nan))
        table = self.table(cols, refs, start)
        joint_run = decode(attrs["joint_run"]) if "joint_run" in attrs else None
        if joint_run is not None and "joint_counts" in cols:
            table = replace(table, joints=self.joint_columns(joint_run, cols))
        return table, refs

    def joint_columns(self, joint_run: dict[str, Any], cols: dict[str, NDArray[Any]]) -> dict[str, Any]:
        """A joint run's joint columns: those derived at its end, else computed now."""
        if all(c in cols for c in joint_tables.COLUMNS):
            return {c: np.asarray(cols[c]) for c in joint_tables.COLUMNS}
        return joint_tables.columns(joint_run, cols, self.rig, self.model_wire, self.per)

    def table(
        self, cols: dict[str, NDArray[Any]], refs: tuple[Sampled | None, ...], start_s: float
    ) -> RunTable:
        t_s = cols["t_s"]
        if math.isnan(start_s):  # unfinished: fall back on the recorded clock
            ok = cols["t_traj_s"] >= 0
            start_s = float(t_s[ok][0] - cols["t_traj_s"][ok][0]) if ok.any() else 0.0
        return RunTable.build(
            t_s=t_s,
            start_s=start_s,
            refs=refs,
            switch=cols["switch"].astype(np.bool_),
            T_meas_C=cols["T_meas_C"],
            T_true_C=cols["T_true_C"],
            encoder_counts=cols["encoder_counts"],
            period_ticks=self.per,
            rig=self.rig,
            model_wire=self.model_wire,
        )

    def derived_columns(
        self, path: Path, wire: WireParams | None = None, param_sd: dict[str, float] | None = None
    ) -> dict[str, NDArray[Any]]:
        """A run file's derived columns (runfile.DERIVED), (n, wires) each: the model's and the
        encoder's strain as the CSV has them, and the stress force sensing gives with `wire`
        (the calibration's; the model wire if None)."""
        attrs, cols, _ = runfile.read(path)
        w = wire or self.model_wire
        strain_model, strain_measured, _ = derived.strains(
            cols["T_meas_C"], cols["encoder_counts"], self.rig, w
        )  # the whole run's readings, from STRAIGHT
        sigma, sd = derived.stress(cols["T_meas_C"], cols["encoder_counts"], self.rig, w, self.per, param_sd)
        out: dict[str, NDArray[Any]] = {
            "strain_model": strain_model,
            "strain_measured": strain_measured,
            "stress_MPa": sigma,
            "stress_sd_MPa": sd,
        }
        if "joint_run" in attrs and "joint_counts" in cols:  # each joint's angle, reference, moment
            joint = joint_tables.columns(
                decode(attrs["joint_run"]), cols, self.rig, self.model_wire, self.per
            )
            out.update({k: v for k, v in joint.items() if k in runfile.JOINT_DERIVED})
        return out

    def metrics(self, path: Path, start_s: float | None = None) -> list[dict[str, Any]] | None:
        """The run's figures per wire, from its file."""
        table, refs = self.file_table(path, start_s)
        if len(table.t_s) == 0:
            return None
        out: list[dict[str, Any]] = [mt.to_dict() for mt in table.metrics(refs)]
        if table.joints:  # a joint run: its joint's figures on each wire of the pair
            attrs = runfile.read_attrs(path)
            cols = {"switch": table.switch, "t_traj_s": table.t_traj_s, "T_meas_C": table.T_meas_C}
            for fig in joint_tables.figures(
                decode(attrs["joint_run"]), cols, table.joints, self.rig, self.per
            ):
                for w in fig["wires"]:
                    out[w]["joint"] = fig
        return out
