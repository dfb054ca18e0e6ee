"""Autotuning: a controller's gains searched on the batch simulator, robust to the plant.

The search is scipy's `differential_evolution` (vectorized: one generation is
one batch), over the gains in `SPACES`, on the trajectories given, against K
plant draws: the nominal rig, then K - 1 rigs whose truth (room, a2, RTD lag,
Eq. 12's coefficients) is drawn from the active calibration's uncertainty,
while the controller keeps the calibration's values (it believes the fit).
The objective is the mean over
trajectories and draws of

    rms          the paper's RMS temperature error (°C);
    rms+energy   that plus ENERGY_WEIGHT_C_PER_W x the mean heating power (W);
    max          the worst (trajectory, draw) RMS instead of the mean.

A run that never reaches its reference (no figure) or whose preheat times out
counts as PENALTY_C. The result is reported as a distribution over the
draws (median and worst) for the found and the current gains on the same
draws and seeds, on the trajectories searched and on held-out ones the
search never saw. The runner runs the batches (here, or on a Dask cluster).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import differential_evolution

from smalab.backend.batch_members import Member, MemberResult
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.headless import RunSetup
from smalab.backend.sweep_runners import LocalRunner, Runner
from smalab.backend.trajectories import Sampled
from smalab.sim.params import RigParams

Objective = Literal["rms", "rms+energy", "max"]
OBJECTIVES: tuple[Objective, ...] = ("rms", "rms+energy", "max")
PENALTY_C = 5.0  # a run with no figure counts as this RMS, °C
ENERGY_WEIGHT_C_PER_W = 0.05  # rms+energy: °C of RMS worth one watt of mean heating power
CHUNK_RUNS = 256  # runs per batch call: bounds a generation's memory; a stop acts between chunks
CHUNK_SIM_S = (
    256 * 300.0
)  # simulated s per batch call at most (about 1 s of CPU): long trajectories, smaller chunks

# The gains searched and their bounds (the rule constants stay as they are).
SPACES: dict[ControllerName, tuple[tuple[str, float, float], ...]] = {
    "paper": (
        ("kp", 0.0, 200.0),  # ms/°C
        ("kd", 0.0, 150_000.0),  # ms per (°C/ms)
        ("ki_coeff", 0.0, 0.001),  # ms per (°C·ms) per °C of T_d
        ("kt", 0.0, 3000.0),  # ms/°C^2
    ),
    "model": (
        ("lead_s", 0.0, 1.5),  # s
        ("ki_per_s", 0.0, 2.0),  # 1/s
        ("observer_gain", 0.0, 1.0),
        ("integral_enable_C", 0.1, 3.0),  # °C
    ),
}


@dataclass(frozen=True)
class Uncertainty:
    """1-sd uncertainties of the plant's truth around what the controller knows."""

    ambient_sd_C: float = 0.5
    a2_sd_per_s: float = 0.047 * 0.05
    lag_sd_s: float = 0.03
    a1_rel_sd: float = 0.05  # relative sd of Eq. 12's c1, k1, c2, k2 (when the fit gives none)
    a1_sd: dict[str, float] = field(default_factory=dict)  # absolute sds by ThermalParams name
    source: str = "default (no active calibration): ambient 0.5 °C, a2 5 %, lag 0.03 s, Eq. 12 5 %"

    @classmethod
    def from_calibration(cls, thermal: dict[str, Any], version: int | None) -> Uncertainty:
        """From a calibration record's `thermal` part (backend.instrument.calibration)."""
        a1 = thermal.get("a1_sd") or {}
        names = {"c1": "a1_c1", "k1_per_A2": "a1_k1_per_A2", "c2": "a1_c2", "k2_per_A2": "a1_k2_per_A2"}
        return cls(
            ambient_sd_C=float(thermal.get("ambient_sd_C") or 0.0),
            a2_sd_per_s=float(thermal.get("a2_sd_per_s") or 0.0),
            lag_sd_s=float(thermal.get("lag_sd_s") or 0.0),
            a1_rel_sd=0.0,
            a1_sd={names[k]: float(v) for k, v in a1.items() if k in names and v and math.isfinite(v)},
            source=f"calibration version {version}",
        )


def draw_rigs(rig: RigParams, unc: Uncertainty, k: int, seed: int) -> list[RigParams]:
    """K rigs: `rig` itself (the calibration's values), then K - 1 whose truth is drawn
    around it. With K = 1 the search is not robust: it tunes for the nominal rig."""
    rng = np.random.default_rng(seed)
    out = [rig] if k >= 1 else []
    for _ in range(k - 1):
        th = rig.thermal
        changes: dict[str, float] = {}
        for name in ("a1_c1", "a1_k1_per_A2", "a1_c2", "a1_k2_per_A2"):
            value = getattr(th, name)
            sd = unc.a1_sd.get(name, abs(value) * unc.a1_rel_sd)
            changes[name] = max(1e-6, value + sd * rng.standard_normal())
        a2 = max(1e-4, th.a2_per_s + unc.a2_sd_per_s * rng.standard_normal())
        lag = max(0.0, rig.rtd.lag_s + unc.lag_sd_s * rng.standard_normal())
        ambient = rig.ambient_C + unc.ambient_sd_C * rng.standard_normal()
        out.append(
            replace(
                rig,
                ambient_C=ambient,
                thermal=replace(th, a2_per_s=a2, **changes),
                rtd=replace(rig.rtd, lag_s=lag),
            )
        )
    return out


def gains_from_vector(
    controller: ControllerName, x: Sequence[float] | NDArray[np.float64], base: PaperGains | ModelGains
) -> PaperGains | ModelGains:
    names = [n for n, _, _ in SPACES[controller]]
    values: dict[str, Any] = {n: float(v) for n, v in zip(names, x, strict=True)}
    return replace(base, **values)


def vector_from_gains(controller: ControllerName, gains: PaperGains | ModelGains) -> NDArray[np.float64]:
    return np.array([float(getattr(gains, n)) for n, _, _ in SPACES[controller]])


@dataclass(frozen=True)
class TuneRequest:
    trajectories: tuple[Sampled, ...]
    controller: ControllerName = "paper"
    objective: Objective = "rms"
    budget: int = 200  # candidate gain sets evaluated (each on every trajectory and draw)
    robust: int = 1  # K plant draws
    seed: int = 0
    holdout: tuple[Sampled, ...] = ()
    setup: RunSetup = field(default_factory=RunSetup)  # the rig, what the controller knows, the period
    current_paper: PaperGains = field(default_factory=PaperGains)
    current_model: ModelGains = field(default_factory=ModelGains)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    calibration_version: int | None = None

    def __post_init__(self) -> None:
        if not self.trajectories:
            raise ValueError("give at least one trajectory to tune on")
        if self.controller not in SPACES:
            raise ValueError(f"unknown controller {self.controller!r}; choose paper or model")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; choose one of {', '.join(OBJECTIVES)}")
        if not 1 <= self.budget <= 100_000:
            raise ValueError(f"budget must be 1..100000 candidate gain sets, got {self.budget}")
        if not 1 <= self.robust <= 100:
            raise ValueError(f"robust must be 1..100 plant draws, got {self.robust}")
        for r in (*self.trajectories, *self.holdout):
            if r.open_loop_width_ms is not None:
                raise ValueError("open-loop trajectories have no gains to tune")


@dataclass(frozen=True)
class Figures:
    """One gain set's RMS (°C) over the draws: per trajectory and the mean over trajectories."""

    median_C: float
    worst_C: float
    per_trajectory: tuple[dict[str, Any], ...]  # name, median_C, worst_C


@dataclass(frozen=True)
class TuneResult:
    controller: ControllerName
    gains: dict[str, float]  # the found gains (the whole preset)
    current_gains: dict[str, float]
    objective: Objective
    objective_found: float
    objective_current: float
    found: Figures
    current: Figures
    holdout_found: Figures | None
    holdout_current: Figures | None
    evaluations: int
    best_so_far: tuple[tuple[int, float], ...]  # (evaluations, best objective)
    provenance: dict[str, Any]
    stopped: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def preset(self, name: str) -> dict[str, Any]:
        """The result as a gains preset: the gains, their figures and where they came from."""
        return {
            "name": name,
            "controller": self.controller,
            "gains": self.gains,
            "predicted": {
                "objective": self.objective,
                "found": asdict(self.found),
                "current": asdict(self.current),
                "holdout_found": asdict(self.holdout_found) if self.holdout_found else None,
                "holdout_current": asdict(self.holdout_current) if self.holdout_current else None,
            },
            "provenance": self.provenance,
        }


class _Evaluator:
    """Runs gain sets on every (trajectory, draw) in one batch and scores them."""

    def __init__(self, req: TuneRequest, runner: Runner, refs: Sequence[Sampled]) -> None:
        self.req, self.runner, self.refs = req, runner, list(refs)
        self.rigs = draw_rigs(req.setup.rig, req.uncertainty, req.robust, req.seed)
        self.plant = req.setup.plant_knowledge()  # the controller believes the calibration

    def members(self, gains: Sequence[PaperGains | ModelGains]) -> list[Member]:
        req = self.req
        out = []
        for g in gains:
            for t, ref in enumerate(self.refs):
                for k, rig in enumerate(self.rigs):
                    setup = replace(
                        req.setup,
                        rig=rig,
                        plant=self.plant,
                        controller=req.controller,
                        preheat=ref.kind != "steps",
                        seed=req.seed * 1_000_003 + 1000 * t + k,
                    )
                    out.append(
                        Member(
                            (ref,),
                            setup,
                            paper_gains=g if isinstance(g, PaperGains) else None,
                            model_gains=g if isinstance(g, ModelGains) else None,
                        )
                    )
        return out

    def values(
        self, gains: Sequence[PaperGains | ModelGains], should_stop: Callable[[], bool] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(RMS °C, mean heating power W), each shaped (gain sets, trajectories, draws).

        The runs go to the runner CHUNK_RUNS at a time (fewer for long trajectories, so that a
        chunk is at most CHUNK_SIM_S simulated seconds): a generation of many gain sets x
        trajectories x draws never holds more than one chunk's batch in memory, and a stop
        acts between chunks (raising _Stopped), not only after a whole generation."""
        members = self.members(gains)
        results: list[MemberResult] = []
        longest_s = max((ref.duration_s for ref in self.refs), default=0.0)
        chunk = max(1, min(CHUNK_RUNS, int(CHUNK_SIM_S // max(longest_s, 1.0))))
        for i in range(0, len(members), chunk):
            if should_stop is not None and should_stop():
                raise _Stopped
            results.extend(self.runner.run(members[i : i + chunk]))
        shape = (len(gains), len(self.refs), len(self.rigs))
        rms = np.array([_rms(r) for r in results]).reshape(shape)
        power = np.array([r.energy_J[0] / r.duration_s if r.duration_s > 0 else 0.0 for r in results])
        return rms, power.reshape(shape)

    def score(self, rms: NDArray[np.float64], power: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.req.objective == "max":
            return np.asarray(rms.max(axis=(1, 2)))
        out = rms.mean(axis=(1, 2))
        if self.req.objective == "rms+energy":
            out = out + ENERGY_WEIGHT_C_PER_W * power.mean(axis=(1, 2))
        return np.asarray(out)

    def figures(self, rms: NDArray[np.float64]) -> Figures:
        """rms shaped (trajectories, draws)."""
        mean_over_traj = rms.mean(axis=0)
        per = tuple(
            {
                "name": ref.name or ref.kind,
                "median_C": float(np.median(rms[t])),
                "worst_C": float(np.max(rms[t])),
            }
            for t, ref in enumerate(self.refs)
        )
        return Figures(float(np.median(mean_over_traj)), float(np.max(mean_over_traj)), per)


class _Stopped(Exception):
    """Raised between chunks of a generation when the job is asked to stop."""


def _rms(r: MemberResult) -> float:
    if r.error is not None or not r.metrics:
        return PENALTY_C
    v = r.metrics[0].rms_temperature_error_C
    return PENALTY_C if v is None or not math.isfinite(v) else float(v)


def tune(
    req: TuneRequest,
    runner: Runner | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> TuneResult:
    """Search the gains. progress(evaluations, budget, best objective) after each generation;
    should_stop() -> True ends the search early with the best so far."""
    runner = runner or LocalRunner()
    space = SPACES[req.controller]
    bounds = [(lo, hi) for _, lo, hi in space]
    base: PaperGains | ModelGains = req.current_paper if req.controller == "paper" else req.current_model
    ev = _Evaluator(req, runner, req.trajectories)
    dims = len(space)
    popsize = max(1, min(15, req.budget // dims))  # scipy's population is popsize x dims
    generations = max(0, math.ceil(req.budget / (popsize * dims)) - 1)  # at least the budget
    x0 = np.clip(vector_from_gains(req.controller, base), [b[0] for b in bounds], [b[1] for b in bounds])
    state = {"evals": 0, "best": math.inf, "stopped": False}
    best_x = x0.copy()  # the best vector evaluated so far (the result if a stop cuts a generation)
    curve: list[tuple[int, float]] = []

    def objective(x: NDArray[np.float64], /) -> NDArray[np.float64]:
        cols = x.T if x.ndim == 2 else x[None, :]
        gains = [gains_from_vector(req.controller, c, base) for c in cols]
        score = ev.score(*ev.values(gains, should_stop))
        state["evals"] += len(gains)
        if float(score.min()) < float(state["best"]):
            state["best"] = float(score.min())
            best_x[:] = cols[int(np.argmin(score))]
        curve.append((int(state["evals"]), float(state["best"])))
        if progress is not None:
            progress(int(state["evals"]), req.budget, float(state["best"]))
        return score if x.ndim == 2 else score[:1]

    def callback(intermediate_result: Any) -> bool:
        if should_stop is not None and should_stop():
            state["stopped"] = True
            return True
        return bool(state["evals"] >= req.budget)

    started = time.perf_counter()
    try:
        res_x = differential_evolution(
            objective,  # type: ignore[arg-type]  # vectorized: (dims, S) in, (S,) out
            bounds,  # type: ignore[arg-type]
            x0=x0,
            popsize=popsize,
            maxiter=generations,
            seed=req.seed,
            vectorized=True,
            updating="deferred",
            polish=False,
            tol=0.0,
            init="latinhypercube",
            callback=callback,  # type: ignore[arg-type]  # True stops the search (scipy >= 1.12)
        ).x
    except _Stopped:
        state["stopped"] = True
        res_x = best_x
    found = gains_from_vector(req.controller, res_x, base)
    # The found and the current gains on the same draws and seeds, searched and held out.
    rms, power = ev.values([found, base])
    scores = ev.score(rms, power)
    hold_found = hold_current = None
    if req.holdout:
        hv = _Evaluator(req, runner, req.holdout)
        hrms, _ = hv.values([found, base])
        hold_found, hold_current = hv.figures(hrms[0]), hv.figures(hrms[1])
    return TuneResult(
        controller=req.controller,
        gains={k: float(v) for k, v in asdict(found).items()},
        current_gains={k: float(v) for k, v in asdict(base).items()},
        objective=req.objective,
        objective_found=float(scores[0]),
        objective_current=float(scores[1]),
        found=ev.figures(rms[0]),
        current=ev.figures(rms[1]),
        holdout_found=hold_found,
        holdout_current=hold_current,
        evaluations=int(state["evals"]),
        best_so_far=tuple(curve),
        provenance={
            "trajectories": [r.name or r.kind for r in req.trajectories],
            "holdout": [r.name or r.kind for r in req.holdout],
            "calibration_version": req.calibration_version,
            "uncertainty": req.uncertainty.source,
            "objective": req.objective,
            "budget": req.budget,
            "robust": req.robust,
            "seed": req.seed,
            "period_ms": req.setup.period_ms,
            "runner": runner.describe(),
            "search_s": round(time.perf_counter() - started, 3),
            "optimiser": "scipy.optimize.differential_evolution(vectorized=True)",
        },
        stopped=bool(state["stopped"]),
    )
