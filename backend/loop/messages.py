"""What crosses between the backend and the loop process (pickled).

Commands go in through a pipe and apply at the next tick boundary (gains at
the next PWM period); events come out through a queue, each stamped with the
loop tick it happened at.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions
from smalab.backend.trajectories import Sampled

# --- commands -------------------------------------------------------------


@dataclass(frozen=True)
class StartRun:
    run_id: int
    refs: tuple[Sampled, ...]
    options: ProgramOptions
    paper_gains: PaperGains
    model_gains: ModelGains
    seed: int | None = None  # sim: start from a rig at rest with this seed
    plant: PlantKnowledge | None = None  # the calibration the controllers use (None: the rig's own)


@dataclass(frozen=True)
class StopRun:
    run_id: int


@dataclass(frozen=True)
class EStop:
    source: str = "api"


@dataclass(frozen=True)
class Reset:
    pass


@dataclass(frozen=True)
class SetGains:
    paper: PaperGains
    model: ModelGains


@dataclass(frozen=True)
class Shutdown:
    pass


@dataclass(frozen=True)
class Stall:
    """Tests only (settings.allow_test_commands): block the loop this long."""

    ms: float


Command = StartRun | StopRun | EStop | Reset | SetGains | Shutdown | Stall

# --- events ---------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    tick: int
    t_s: float
    wall_s: float
    kind: str  # loop_ready, run_started, preheat_done, run_ended, tripped, reset,
    # gains_applied, refused, stats, loop_error
    run_id: int | None = None
    data: dict[str, Any] = field(default_factory=dict)
