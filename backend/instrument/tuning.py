"""Tuning jobs: `backend.tuning` searches run in a background thread, with progress.

One search at a time per instrument (a second is refused, 409). A job's
state goes queued -> running -> done | failed | stopped; its progress is the
candidates evaluated over the budget, with the time left estimated from the
rate so far and the best-so-far curve. A finished job's result is saved as a
gains preset with its provenance under <storage>/gain_presets/, and the
presets can be listed and read back. The search runs on the simulated model
of this rig as the active calibration describes it (room, a2, RTD lag,
Eqs. 11-13), its plant draws from that calibration's uncertainty; its
batches run in the server's process, or on the Dask cluster named by
SMALAB_DASK_SCHEDULER in the server's environment.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.errors import Conflict, NotFound
from smalab.backend.headless import RunSetup
from smalab.backend.sweep_runners import runner_for
from smalab.backend.trajectories import Sampled
from smalab.backend.tuning import Objective, TuneRequest, Uncertainty, tune
from smalab.sim.params import RigParams, WireParams

MAX_JOBS_KEPT = 50


@dataclass
class TuneJob:
    id: int
    controller: ControllerName
    objective: Objective
    budget: int
    robust: int
    state: str = "queued"
    evaluations: int = 0
    best: float | None = None
    best_so_far: list[tuple[int, float]] = field(default_factory=list)
    started_s: float | None = None
    eta_s: float | None = None
    error: str | None = None
    result: dict[str, Any] | None = None
    preset: str | None = None
    stop: threading.Event = field(default_factory=threading.Event)

    def public(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "state": self.state,
            "controller": self.controller,
            "objective": self.objective,
            "budget": self.budget,
            "robust": self.robust,
            "evaluations": self.evaluations,
            "progress": min(1.0, self.evaluations / self.budget) if self.budget else 0.0,
            "eta_s": self.eta_s,
            "best": self.best,
            "best_so_far": [list(p) for p in self.best_so_far],
            "error": self.error,
            "result": self.result,
            "preset": self.preset,
        }


def model_rig(rig: RigParams, plant: PlantKnowledge) -> RigParams:
    """The simulated rig as the calibration describes it: its room, Eqs. 11/12 and RTD lag."""
    return replace(
        rig,
        ambient_C=plant.ambient_C,
        current_A=plant.current_A,
        thermal=plant.thermal,
        rtd=replace(rig.rtd, lag_s=plant.sensor_lag_s),
    )


class TuningJobs:
    def __init__(self, storage: Path) -> None:
        self.presets = storage / "gain_presets"
        self._jobs: dict[int, TuneJob] = {}
        self._lock = threading.Lock()
        self._next = 1

    def start(
        self,
        *,
        trajectories: tuple[Sampled, ...],
        holdout: tuple[Sampled, ...],
        controller: ControllerName,
        objective: Objective,
        budget: int,
        robust: int,
        seed: int,
        rig: RigParams,
        model_wire: WireParams,
        plant: PlantKnowledge,
        calibration: dict[str, Any] | None,
        calibration_version: int | None,
        current: tuple[PaperGains, ModelGains],
    ) -> TuneJob:
        unc = (
            Uncertainty.from_calibration(calibration, calibration_version)
            if calibration is not None
            else Uncertainty()
        )
        setup = RunSetup(
            rig=model_rig(rig, plant), model_wire=model_wire, plant=plant, period_ms=plant.period_ms
        )
        req = TuneRequest(  # raises ValueError (422) for a bad request, before a job exists
            trajectories,
            controller=controller,
            objective=objective,
            budget=budget,
            robust=robust,
            seed=seed,
            holdout=holdout,
            setup=setup,
            current_paper=current[0],
            current_model=current[1],
            uncertainty=unc,
            calibration_version=calibration_version,
        )
        with self._lock:
            if any(j.state in ("queued", "running") for j in self._jobs.values()):
                raise Conflict("a tuning job is already running; stop it or wait for it")
            job = TuneJob(self._next, controller, objective, budget, robust)
            self._next += 1
            self._jobs[job.id] = job
            for old in sorted(self._jobs)[:-MAX_JOBS_KEPT]:
                del self._jobs[old]
        threading.Thread(target=self._run, args=(job, req), name=f"tune-{job.id}", daemon=True).start()
        return job

    def _run(self, job: TuneJob, req: TuneRequest) -> None:
        job.state, job.started_s = "running", time.monotonic()

        def progress(done: int, budget: int, best: float) -> None:
            job.evaluations, job.best = done, best
            job.best_so_far.append((done, best))
            elapsed = time.monotonic() - (job.started_s or time.monotonic())
            job.eta_s = elapsed / done * max(0, budget - done) if done else None

        try:
            runner, client = runner_for(None)  # a Dask cluster when the server has SMALAB_DASK_SCHEDULER
        except ValueError as exc:
            job.state, job.error = "failed", str(exc)
            return
        try:
            res = tune(req, runner=runner, progress=progress, should_stop=job.stop.is_set)
        except Exception as exc:  # a job reports its failure; the server goes on
            job.state, job.error = "failed", f"{type(exc).__name__}: {exc}"
            return
        finally:
            if client is not None:
                client.close()
        job.result = res.to_dict()
        job.eta_s = 0.0
        if res.stopped and job.evaluations == 0:  # nothing was searched: the "found" gains are the current
            job.state, job.error = "stopped", "stopped before any candidate was evaluated: no preset saved"
            return
        name = f"tune-{job.id}-{req.controller}-{int(time.time())}"
        preset = res.preset(name)
        try:
            self.presets.mkdir(parents=True, exist_ok=True)
            tmp = self.presets / f".{name}.json.tmp"
            tmp.write_text(json.dumps(preset, indent=2) + "\n")
            tmp.replace(self.presets / f"{name}.json")
            job.preset = name
        except OSError as exc:
            job.error = f"the preset could not be saved: {exc}"
        job.state = "stopped" if res.stopped else "done"

    def get(self, jid: int) -> TuneJob:
        job = self._jobs.get(jid)
        if job is None:
            raise NotFound(f"no tuning job {jid}")
        return job

    def latest(self, limit: int) -> list[TuneJob]:
        """The kept jobs, newest first, at most `limit` (the panel shows the latest after a reload)."""
        with self._lock:
            return [self._jobs[i] for i in sorted(self._jobs, reverse=True)[:limit]]

    def stop(self, jid: int) -> TuneJob:
        job = self.get(jid)
        job.stop.set()
        return job

    def save_preset(self, jid: int, name: str) -> dict[str, Any]:
        """A finished job's preset saved again under a name the user chose (the job's own
        stays); Conflict if the job has no preset or the name is taken."""
        job = self.get(jid)
        if job.preset is None:
            raise Conflict(f"tuning job {jid} has no saved result to name ({job.state})")
        source = self.preset(job.preset)
        with self._lock:
            path = self.presets / f"{name}.json"
            if path.exists():
                raise Conflict(f"a gains preset named {name!r} exists already")
            data = dict(
                source, name=name, provenance=dict(source.get("provenance", {}), saved_from=job.preset)
            )
            tmp = self.presets / f".{name}.json.tmp"
            tmp.write_text(json.dumps(data, indent=2) + "\n")
            tmp.replace(path)
        return data

    def list_presets(self) -> list[dict[str, Any]]:
        if not self.presets.is_dir():
            return []
        out = []
        for p in sorted(self.presets.glob("*.json")):
            try:
                out.append(json.loads(p.read_text()))
            except (OSError, json.JSONDecodeError):
                continue
        return out

    def preset(self, name: str) -> dict[str, Any]:
        path = self.presets / f"{name}.json"
        if "/" in name or name.startswith(".") or not path.is_file():
            raise NotFound(f"no gains preset {name!r}")
        data: dict[str, Any] = json.loads(path.read_text())
        return data
