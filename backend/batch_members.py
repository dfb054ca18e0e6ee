"""The batch simulator's members and their results: what `run_batch` takes and gives, and its checks."""

from __future__ import annotations

from dataclasses import dataclass, field

from smalab.backend import metrics
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import WireGains
from smalab.backend.headless import RunSetup
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import Sampled
from smalab.sim.rig import check_load


@dataclass(frozen=True)
class Member:
    """One run of a batch: what `headless.run(refs, setup, controllers)` takes, and the gains.

    paper_gains / model_gains apply to every wire (None: the defaults); wire_gains,
    one per wire, override them wire by wire (as `headless.run` takes them)."""

    refs: tuple[Sampled | None, ...]
    setup: RunSetup = field(default_factory=RunSetup)
    controllers: tuple[ControllerName, ...] = ()
    paper_gains: PaperGains | None = None
    model_gains: ModelGains | None = None
    wire_gains: tuple[WireGains | None, ...] = ()


@dataclass(frozen=True)
class MemberResult:
    metrics: tuple[metrics.Metrics, ...]  # per wire, as headless.run's
    energy_J: tuple[float, ...]  # per wire: I^2 R over the ticks switched on, preheat included, J
    error: str | None  # why the run stopped short (a preheat that timed out); metrics empty then
    table: RunTable | None  # per tick, only when asked for
    ticks: int
    duration_s: float  # the run's rig time, preheat included, s


def check_member(m: Member) -> None:
    """A clear ValueError for a member the batch simulator cannot run."""
    rig = m.setup.rig
    if len(m.refs) != rig.n_wires:
        raise ValueError(f"{len(m.refs)} trajectories for {rig.n_wires} wires")
    if not any(r is not None for r in m.refs):
        raise ValueError("every wire is held off: a run needs at least one trajectory")
    for r in m.refs:
        if r is not None and r.open_loop_width_ms is not None:
            raise ValueError("the batch simulator runs closed-loop trajectories; run open-loop ones headless")
    if m.controllers and len(m.controllers) != len(m.refs):
        raise ValueError(f"{len(m.controllers)} controllers for {len(m.refs)} wires")
    for c in m.controllers or (m.setup.controller,):
        if c not in ("paper", "model"):
            raise ValueError(f"unknown controller {c!r}; choose paper or model")
    check_load(rig.load, rig.true_wire)
