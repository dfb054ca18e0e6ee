"""A run's start in the loop: why a StartRun is refused, and the RunProgram it runs."""

from __future__ import annotations

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.program import RunProgram
from smalab.backend.loop import messages as m
from smalab.backend.loop.config import LoopConfig


def refusal(cmd: m.StartRun, tripped: str | None, run_id: int | None, n_wires: int) -> str | None:
    """Why the loop cannot start this run now (None: it can)."""
    if tripped is not None:
        return f"tripped: {tripped}; reset first"
    if run_id is not None:
        return f"run {run_id} is running"
    if len(cmd.refs) != n_wires:
        return f"{len(cmd.refs)} trajectories for {n_wires} wires"
    if all(r is None for r in cmd.refs):
        return "every wire is held off"
    if missing := cmd.unplanned():
        return f"wire {missing[0]}'s heating plan is missing (the server makes it before the start)"
    return None


def run_program(cmd: m.StartRun, cfg: LoopConfig) -> RunProgram:
    """The run's program, with the command's gains (a change held from before the run: its first period)."""
    plant = cmd.plant if cmd.plant is not None else PlantKnowledge.for_rig(cfg.rig, cfg.period_ms)
    return RunProgram(
        cmd.refs,
        plant,
        cmd.options,
        cmd.paper_gains,
        cmd.model_gains,
        controllers=cmd.controllers,
        wire_gains=cmd.wire_gains,
        plans=cmd.plans,
    )
