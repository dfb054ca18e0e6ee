"""The `planned` controller's heating plans for runs on the instrument, made in the server.

A run with a `planned` wire needs its heating plan (control.heating_plan) before the
loop can start it: seconds of CPU (about 11 s for a 120 s polynomial at 20 ms,
docs/tuning.md), so it is made when the run reaches the head of the queue, in a
worker process of its own (never in the loop process, never on the API's event loop,
and not holding the server's GIL), for the rig's model as the run starts (the active
calibration where one exists), the run's trajectory, preheat and PWM period. The
run is `planning` meanwhile; a stop, an e-stop or a trip ends the worker at once.

One plan at a time server-wide: `PLANNING` is the lock POST /api/plans takes too.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from smalab.backend.control.controllers import PlannedController, PlantKnowledge, needs_plan
from smalab.backend.control.heating_plan import HeatingPlan
from smalab.backend.control.planned import PlannedGains
from smalab.backend.errors import Invalid
from smalab.backend.trajectories import Sampled

log = logging.getLogger("smalab")

PLANNING = threading.Lock()  # one plan at a time server-wide: run plans and POST /api/plans
MAX_PLANNED_S = 300.0  # the longest trajectory a run's plan is made for, s
# The plan's CPU, measured on this 2-core machine (docs/tuning.md): 11-13 s for a 120 s
# polynomial at 20 or 200 ms, 62 s for 300 s at 20 ms (its optimiser's iterations cost more
# with more periods). The estimate the panel shows: the larger of 0.1 s per trajectory second
# and that line's 0.28 s/s - 22 s, plus the worker's start (a fresh interpreter importing
# numpy and scipy), s. A busy machine takes longer.
PLAN_S_PER_TRAJ_S = (0.1, 0.28, 22.0)
WORKER_START_S = 2.0


POOR_PLAN_RMS_C = 0.5  # °C: a plan predicting worse than this says so (the polynomials' plans: ~0.05)


def planned_wires(controllers: Sequence[str], refs: Sequence[Sampled | None]) -> list[int]:
    """The wires whose controller needs a plan made (a step sequence is left to `model`,
    as the headless run does; open-loop and held-off wires need none)."""
    return [
        w
        for w, (c, r) in enumerate(zip(controllers, refs, strict=True))
        if r is not None and needs_plan(c, r)
    ]


def check(controllers: Sequence[str], refs: Sequence[Sampled | None]) -> None:
    """A run's planned wires can be planned: Invalid in words otherwise (nothing is started)."""
    for w in planned_wires(controllers, refs):
        ref = refs[w]
        assert ref is not None
        if ref.kind == "joint_plan":
            raise Invalid(f"wire {w}: a joint run's programs are followed by paper or model, not planned")
        if ref.duration_s > MAX_PLANNED_S:
            raise Invalid(
                f"wire {w}: the planned controller plans trajectories up to {MAX_PLANNED_S:g} s "
                f"(this one lasts {ref.duration_s:g} s); split it, or use the model controller"
            )


def estimate_s(refs: Sequence[Sampled]) -> float:
    """About how long the plans for these references take, s (one worker, one after another)."""
    a, b, c = PLAN_S_PER_TRAJ_S
    return WORKER_START_S + sum(max(a * r.duration_s, b * r.duration_s - c) for r in refs)


def _plan_all(jobs: list[tuple[Sampled, PlantKnowledge, bool, float | None]]) -> list[HeatingPlan | None]:
    # The headless path's own construction (PlannedController plans in its constructor),
    # so a run's plan is the headless run's for the same rig model, trajectory, preheat and
    # width clamp (the plan is made within the run's widest pulse, not cut by it).
    return [
        PlannedController(ref, plant, preheat=preheat, gains=PlannedGains(), max_width_ms=widest).plan
        for ref, plant, preheat, widest in jobs
    ]


def _exit_with(parent_pid: int) -> None:
    """End this worker when the server that started it is gone (a SIGKILL leaves no one to
    terminate it: it would plan on, orphaned, for minutes of CPU)."""
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(1)


def _worker(
    conn: Any, jobs: list[tuple[Sampled, PlantKnowledge, bool, float | None]], parent_pid: int
) -> None:
    threading.Thread(target=_exit_with, args=(parent_pid,), name="smalab-plan-parent", daemon=True).start()
    try:
        conn.send(("ok", _plan_all(jobs)))
    except Exception as exc:  # said to the run, in words
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


@dataclass
class PlanningJob:
    run_id: int
    started_s: float  # wall clock, s since the epoch
    estimate_s: float
    waiting: bool = True  # for the planner lock (another plan is being made)
    cancelled: bool = False
    proc: Any = None


def provenance(
    plan: HeatingPlan | None,
    plant: PlantKnowledge,
    version: int | None,
    planning_s: float,
    preheat: bool,
    max_width_ms: float | None,
) -> dict[str, Any]:
    """What a wire's plan was made from and what it predicts (stored with the run)."""
    base: dict[str, Any] = {
        "calibration_version": version,
        "period_ms": plant.period_ms,
        "thermal": asdict(plant.thermal),
        "ambient_C": plant.ambient_C,
        "current_A": plant.current_A,
        "sensor_lag_s": plant.sensor_lag_s,
        "preheat": preheat,
        "max_width_ms": max_width_ms,
        "gains": asdict(PlannedGains()),
        "planning_s": planning_s,
    }
    if plan is None:
        return {**base, "plan": "none: a step sequence is left to the model controller"}
    out = {**base, "plan": "made", "periods": len(plan.width_ms), "predicted_rms_C": plan.rms_C}
    if plan.rms_C > POOR_PLAN_RMS_C:
        out["warning"] = (
            f"the plan itself predicts an RMS error of {plan.rms_C:.3g} °C: the trajectory asks for more "
            "heating, or faster cooling, than this wire can give (no controller follows it closer)"
        )
    return out


class Planner:
    """Makes one run's plans at a time in a worker process; says the result through `done`
    (called from the planner's thread: the plans per wire, or the reason it failed)."""

    def __init__(
        self, done: Callable[[int, list[HeatingPlan | None] | None, str | None, float], None]
    ) -> None:
        self._done = done
        self._ctx = mp.get_context("spawn")
        self.job: PlanningJob | None = None
        self._guard = threading.Lock()
        # The last plan's time against its estimate: this machine's speed now (a busy machine
        # takes several times the measured CPU), so the next estimate says what it will take.
        self.pace = 1.0

    def start(
        self, run_id: int, jobs: list[tuple[Sampled, PlantKnowledge, bool, float | None]]
    ) -> PlanningJob:
        job = PlanningJob(run_id, time.time(), self.pace * estimate_s([r for r, _, _, _ in jobs]))
        self.job = job
        threading.Thread(
            target=self._run, args=(job, jobs), name=f"smalab-plan-{run_id}", daemon=True
        ).start()
        return job

    def cancel(self, run_id: int | None = None) -> bool:
        """End the job (run_id None: whichever there is); True when there was one."""
        with self._guard:
            job = self.job
            if job is None or (run_id is not None and job.run_id != run_id):
                return False
            job.cancelled = True
            self.job = None
            if job.proc is not None and job.proc.is_alive():
                job.proc.terminate()
        return True

    def _run(self, job: PlanningJob, jobs: list[tuple[Sampled, PlantKnowledge, bool, float | None]]) -> None:
        while not PLANNING.acquire(timeout=0.2):  # another plan is being made: wait for it
            if job.cancelled:
                return
        t0 = time.monotonic()
        plans: list[HeatingPlan | None] | None = None
        error: str | None = None
        try:
            parent, child = self._ctx.Pipe(duplex=False)
            with self._guard:
                if job.cancelled:
                    return
                job.waiting = False
                job.proc = self._ctx.Process(
                    target=_worker, args=(child, jobs, os.getpid()), name="smalab-plan", daemon=True
                )
                job.proc.start()
            child.close()
            try:
                status, value = parent.recv()
            except EOFError:  # terminated (cancelled), or the worker died
                job.proc.join(5.0)  # its exit code is known once it is joined
                status, value = "error", f"the planning worker ended (exit code {job.proc.exitcode})"
            finally:
                parent.close()
                job.proc.join(5.0)
            if status == "ok":
                plans = value
            else:
                error = str(value)
        except Exception as exc:  # a worker that cannot start: the run is told
            error = f"{type(exc).__name__}: {exc}"
        finally:
            PLANNING.release()
        if job.cancelled:
            return
        with self._guard:
            if self.job is job:
                self.job = None
        took = time.monotonic() - t0
        if error is not None:
            log.error("run %s: its heating plan failed: %s", job.run_id, error)
        else:
            self.pace = min(max(self.pace * took / max(job.estimate_s, 1e-3), 0.5), 20.0)
        self._done(job.run_id, plans, error, took)
