"""Parameter studies: gains x trajectories x seeds x plant draws x period, on the batch simulator.

A study file (TOML) names the axes; every combination is one run, one row of
the results table (its parameters and the paper's figures). Paths in the file
are relative to the file. Example (examples/study_paper_period.toml):

    name = "the paper's gains at three periods"
    controller = "paper"
    trajectories = ["poly7_heating.json", "steps_paper.json"]
    seeds = [0, 1, 2]
    period_ms = [100, 200, 400]
    plant_draws = 0          # K rigs drawn from the uncertainty (0: the rig as given)
    # rig = "../rigs/sim-warm-room.toml"
    tables = false           # also an HDF5 of every run's per-tick table

    [[gains]]
    name = "paper"           # the defaults
    [[gains]]
    name = "stiffer"
    kp = 80.0
    kd = 30000.0

A bad file is refused with its line and field, as rig files are.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from smalab.backend.batch_members import Member, MemberResult
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.headless import RunSetup
from smalab.backend.rigfile import RigFileError, load_rig_file
from smalab.backend.sweep_runners import LocalRunner, Runner
from smalab.backend.tomlfile import key_lines, locate, parse_toml, read_text
from smalab.backend.trajectories import Sampled, StrictSpec, TrajectoryError, parse_csv, parse_json, sample
from smalab.backend.tuning import Uncertainty, draw_rigs

MAX_RUNS = 1_000_000


class StudyError(ValueError):
    """A study file that cannot run; the message names the line and the field."""


class GainsEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)
    name: str = Field(min_length=1, max_length=100)
    # Any PaperGains / ModelGains field, by name (checked against the controller's).
    kp: float | None = None
    kd: float | None = None
    ki_coeff: float | None = None
    kt: float | None = None
    band_ms: float | None = None
    boost_C: float | None = None
    overshoot_factor: float | None = None
    lead_s: float | None = None
    ki_per_s: float | None = None
    integral_max_C: float | None = None
    integral_enable_C: float | None = None
    max_rate_C_per_s: float | None = None
    observer_gain: float | None = None
    kick_gain: float | None = None
    kick_window_s: float | None = None
    kick_max_step_C: float | None = None

    def values(self) -> dict[str, float]:
        return {k: v for k, v in self.model_dump().items() if k != "name" and v is not None}


class StudyFile(StrictSpec):
    name: str = Field(default="study", max_length=200)
    controller: Literal["paper", "model"] = "paper"
    trajectories: list[str] = Field(min_length=1, max_length=1000)
    seeds: list[int] = Field(default=[0], min_length=1, max_length=10_000)
    period_ms: list[float] = Field(default=[200.0], min_length=1, max_length=100)
    plant_draws: int = Field(default=0, ge=0, le=1000)
    draw_seed: int = 0
    rig: str | None = None
    preheat: Literal["auto", "always", "never"] = "auto"  # auto: every trajectory but steps
    tables: bool = False
    gains: list[GainsEntry] = Field(default_factory=lambda: [GainsEntry(name="default")], max_length=10_000)

    @model_validator(mode="after")
    def _check(self) -> StudyFile:
        names = [g.name for g in self.gains]
        if len(set(names)) != len(names):
            raise ValueError("gains names must differ")
        allowed = set(
            PaperGains.__dataclass_fields__ if self.controller == "paper" else ModelGains.__dataclass_fields__
        )
        for i, g in enumerate(self.gains):
            wrong = set(g.values()) - allowed
            if wrong:
                raise ValueError(
                    f"gains[{i}] ({g.name}): {', '.join(sorted(wrong))} "
                    f"not a gain of the {self.controller} controller"
                )
        return self

    @field_validator("period_ms")
    @classmethod
    def _periods(cls, value: list[float]) -> list[float]:
        for p in value:
            if not 20.0 <= p <= 1000.0:
                raise ValueError(f"period_ms {p:g} is outside 20..1000 ms (as in a rig file)")
            if abs(p / 2.0 - round(p / 2.0)) > 1e-9:
                raise ValueError(f"period_ms {p:g} is not a whole number of the loop's 2 ms ticks")
        return value


@dataclass(frozen=True)
class Run:
    """One row's parameters."""

    gains: str
    trajectory: str
    seed: int
    draw: int  # -1: the rig as given
    period_ms: float


@dataclass(frozen=True)
class Study:
    file: StudyFile
    source: Path
    runs: tuple[Run, ...]
    members: tuple[Member, ...]


def parse_study(text: str, source: str = "<study>") -> StudyFile:
    return parse_toml(text, source, StudyFile, StudyError)


def _load_trajectory(path: Path, setup: RunSetup, where: str) -> Sampled:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise StudyError(f"{where}: cannot read {path}: {exc.strerror or exc}") from None
    try:
        traj = (
            parse_csv(text, name=path.stem) if path.suffix.lower() == ".csv" else parse_json(json.loads(text))
        )
        ref = sample(traj, setup.limits())
    except json.JSONDecodeError as exc:
        raise StudyError(f"{where}: {path} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except TrajectoryError as exc:
        raise StudyError(f"{where}: {path}: {exc}") from None
    if ref.open_loop_width_ms is not None:
        raise StudyError(f"{where}: {path} is open loop; a study runs closed-loop trajectories")
    return replace(ref, name=ref.name or path.stem)


def load_study(path: Path) -> Study:
    text = read_text(path, "study file", StudyError)
    f = parse_study(text, str(path))
    lines = key_lines(text)
    base = RunSetup(controller=f.controller)
    if f.rig is not None:
        try:
            spec = load_rig_file((path.parent / f.rig).resolve())
        except RigFileError as exc:
            raise StudyError(f"{path} line {locate(('rig',), lines)}, rig: {exc}") from None
        if spec.driver != "sim":
            raise StudyError(f"{path} line {locate(('rig',), lines)}, rig: {f.rig} is not a simulated rig")
        base = replace(base, rig=spec.rig, model_wire=spec.model_wire, plant=spec.plant)
    n = len(f.gains) * len(f.trajectories) * len(f.seeds) * max(1, f.plant_draws) * len(f.period_ms)
    if n > MAX_RUNS:
        raise StudyError(f"{path}: the study is {n} runs; the limit is {MAX_RUNS}")
    runs: list[Run] = []
    members: list[Member] = []
    # plant_draws K: the rig as given (draw 0), then K - 1 drawn around it.
    rigs = draw_rigs(base.rig, Uncertainty(), f.plant_draws, f.draw_seed) if f.plant_draws else [base.rig]
    for period in f.period_ms:
        knowledge = replace(base.plant_knowledge(), period_ms=period)
        setup0 = replace(base, period_ms=period, plant=knowledge)
        refs = [
            _load_trajectory(
                (path.parent / t).resolve(),
                setup0,
                f"{path} line {locate(('trajectories',), lines)}, trajectories[{i}]",
            )
            for i, t in enumerate(f.trajectories)
        ]
        for g in f.gains:
            try:
                pg = replace(PaperGains(), **g.values()) if f.controller == "paper" else None
                mg = replace(ModelGains(), **g.values()) if f.controller == "model" else None
            except ValueError as exc:
                raise StudyError(
                    f"{path} line {locate(('gains',), lines)}, gains ({g.name}): {exc}"
                ) from None
            for ref in refs:
                for seed in f.seeds:
                    for d, rig in enumerate(rigs):
                        preheat = f.preheat == "always" or (f.preheat == "auto" and ref.kind != "steps")
                        setup = replace(setup0, rig=rig, seed=seed, preheat=preheat)
                        members.append(Member((ref,), setup, paper_gains=pg, model_gains=mg))
                        runs.append(
                            Run(g.name, ref.name or ref.kind, seed, d if f.plant_draws else -1, period)
                        )
    return Study(f, path, tuple(runs), tuple(members))


def rows(study: Study, results: Sequence[MemberResult]) -> list[dict[str, Any]]:
    gains = {g.name: g.values() for g in study.file.gains}
    out = []
    for run, res in zip(study.runs, results, strict=True):
        row: dict[str, Any] = {"controller": study.file.controller, **asdict(run)}
        for k, v in gains[run.gains].items():
            row[f"gain_{k}"] = v
        m = res.metrics[0].to_dict() if res.metrics else {}
        for key in ("rms_temperature_error_C", "rms_temperature_error_true_C", "rms_strain_error",
                    "max_temperature_C", "counted_s", "steps_reached", "steps_total"):  # fmt: skip
            row[key] = m.get(key)
        row["energy_J"] = res.energy_J[0] if res.energy_J else None
        row["duration_s"] = res.duration_s
        row["error"] = res.error or ""
        out.append(row)
    return out


def write_table(table: list[dict[str, Any]], path: Path) -> None:
    """CSV, or Parquet for a .parquet path (pyarrow)."""
    columns: list[str] = []
    for r in table:
        columns.extend(k for k in r if k not in columns)
    if path.suffix.lower() == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ValueError(
                f"{path}: a Parquet table needs pyarrow, which is not installed: "
                "pip install 'smalab[parquet]' (or write .csv)"
            ) from None

        pq.write_table(pa.table({c: [r.get(c) for r in table] for c in columns}), path)
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in table:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})


def write_tables_hdf5(study: Study, results: Sequence[MemberResult], path: Path) -> None:
    import h5py

    with h5py.File(path, "w") as h5:
        h5.attrs["study"] = study.file.name
        for i, (run, res) in enumerate(zip(study.runs, results, strict=True)):
            if res.table is None:
                continue
            g = h5.create_group(f"run_{i:06d}")
            for k, v in asdict(run).items():
                g.attrs[k] = v
            t = res.table
            for col in ("t_s", "t_traj_s", "T_ref_C", "T_meas_C", "T_true_C", "width_ms", "strain_model",
                        "strain_measured", "encoder_counts"):  # fmt: skip
                g.create_dataset(col, data=getattr(t, col), compression="gzip")


@dataclass(frozen=True)
class Bars:
    """One series of the summary figure: per gain set, the median RMS and its min-max spread."""

    label: str
    median_C: list[float]  # °C, one per gain set (nan: no finite figure)
    below_C: list[float]  # median - min, °C
    above_C: list[float]  # max - median, °C


def summary_bars(study: Study, table: list[dict[str, Any]]) -> list[Bars]:
    """A series per trajectory, and per period when the study has more than one (a 20 ms
    and a 200 ms run of the same gains are different figures, not one spread)."""
    import numpy as np

    gains = [g.name for g in study.file.gains]
    by_period = len(study.file.period_ms) > 1
    keys = list(dict.fromkeys((r["trajectory"], r["period_ms"] if by_period else None) for r in table))
    out = []
    for tr, period in keys:
        med, lo, hi = [], [], []
        for g in gains:
            v = [
                r["rms_temperature_error_C"] for r in table
                if r["gains"] == g and r["trajectory"] == tr and (period is None or r["period_ms"] == period)
            ]  # fmt: skip
            v = [x for x in v if x is not None and math.isfinite(x)]
            m = float(np.median(v)) if v else math.nan
            med.append(m)
            lo.append(m - min(v) if v else 0.0)
            hi.append(max(v) - m if v else 0.0)
        out.append(Bars(tr if period is None else f"{tr}, {period:g} ms", med, lo, hi))
    return out


def summary_figure(study: Study, table: list[dict[str, Any]], path: Path) -> None:
    """The RMS temperature error per gain set and series (`summary_bars`): median over the rest
    (seeds, plant draws), and the spread."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    gains = [g.name for g in study.file.gains]
    series = summary_bars(study, table)
    fig = Figure(figsize=(max(6.0, 1.2 * len(gains) * len(series)), 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(1, len(series))
    for j, b in enumerate(series):
        xs = np.arange(len(gains)) + j * width
        ax.bar(xs, b.median_C, width, yerr=[b.below_C, b.above_C], capsize=3, label=b.label)
    ax.set_xticks(np.arange(len(gains)) + width * (len(series) - 1) / 2, gains)
    ax.set_ylabel("RMS temperature error, °C (median; bars: min-max)")
    ax.set_title(f"{study.file.name}: {len(table)} runs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run_study(
    study: Study,
    runner: Runner | None = None,
    progress: Callable[[int, int], None] | None = None,
    rounds: int = 20,
) -> list[MemberResult]:
    """Every run of the study, in rounds (each one batch for the runner), reporting progress."""
    runner = runner or LocalRunner()
    members = list(study.members)
    size = max(1, math.ceil(len(members) / rounds))
    out: list[MemberResult] = []
    for i in range(0, len(members), size):
        out.extend(runner.run(members[i : i + size], tables=study.file.tables))
        if progress is not None:
            progress(len(out), len(members))
    return out
