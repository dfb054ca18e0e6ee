"""One run's sequence, shared by headless runs and the loop: the trajectory's
clock (with the optional preheat), each wire's program (its reference and
controller, or held off), and the widths for each PWM period. No clock of
its own: the caller says when a period starts and what the RTDs read.

All wires share one supply and one PWM period (section 2.5): each has its
own trajectory and controller; a wire held off (no trajectory) gets width 0
and no reference, and does not count toward the run's length.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.controllers import (
    Controller,
    ControllerName,
    HeldOff,
    ModelController,
    PaperController,
    PlannedController,
    PlantKnowledge,
    make_controller,
)
from smalab.backend.control.heating_plan import HeatingPlan
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.segmented import SegmentedController
from smalab.backend.trajectories import Sampled

PLANNED = "joint_plan"  # a reference's kind: a joint planner's program, NaN where the wire is off


@dataclass(frozen=True)
class ProgramOptions:
    controller: ControllerName = "paper"
    preheat: bool = False  # hold the first value until reached, then start the clock
    settle_s: float = 10.0  # after the preheat reaches the first value, s
    preheat_max_s: float = 600.0  # give up a preheat that takes longer, s
    # The widest pulse asked for, ms: the instrument keeps its controllers under the
    # safety duty limit (the limit stays a trip for anything else). None: the period.
    max_width_ms: float | None = None


# °C: a preheat has reached its first value when the reading is this close below it: half
# the RTD's 0.01 °C step, so a quantised reading reaches it exactly when it reads the value (a
# value on the step's grid), and a noiseless, unquantised one that settles a float hair below
# it (as it does on some CPUs) is not held for ever.
PREHEAT_REACHED_C = 0.005


class PreheatTimeout(RuntimeError):
    pass


@dataclass(frozen=True)
class WireGains:
    """One wire's gains (each controller reads its own kind)."""

    paper: PaperGains = field(default_factory=PaperGains)
    model: ModelGains = field(default_factory=ModelGains)


class RunProgram:
    def __init__(
        self,
        refs: Sequence[Sampled | None],
        plant: PlantKnowledge,
        options: ProgramOptions,
        paper_gains: PaperGains | None = None,
        model_gains: ModelGains | None = None,
        controllers: Sequence[ControllerName] = (),
        wire_gains: Sequence[WireGains | None] = (),
        plans: Sequence[HeatingPlan | None] = (),
    ) -> None:
        """refs: one per wire (None: held off); controllers: one per wire (empty:
        options.controller for every wire); wire_gains: one per wire (empty or
        None: paper_gains / model_gains); plans: one per wire, a `planned` wire's
        heating plan made beforehand (empty or None: made here)."""
        self.refs = list(refs)
        if not any(r is not None for r in self.refs):
            raise ValueError("every wire is held off: a run needs at least one trajectory")
        names = list(controllers) or [options.controller] * len(self.refs)
        if len(names) != len(self.refs):
            raise ValueError(f"{len(names)} controllers for {len(self.refs)} wires")
        self.plant = plant
        self.options = options
        self.period_s = plant.period_ms / 1000.0
        self.duration_s = max(r.duration_s for r in self.refs if r is not None)
        given = list(plans) or [None] * len(self.refs)
        self.controllers: list[Controller] = [
            (
                SegmentedController(name, r, plant)
                if r.kind == PLANNED
                else make_controller(
                    name, r, plant, preheat=options.preheat, plan=plan, max_width_ms=options.max_width_ms
                )
            )
            if r is not None
            else HeldOff()
            for name, r, plan in zip(names, self.refs, given, strict=True)
        ]
        self.set_gains(paper_gains, model_gains)
        for w, g in enumerate(wire_gains):
            if g is not None:
                self.set_wire_gains(w, g.paper, g.model)
        closed_loop = [r is not None and r.open_loop_width_ms is None for r in self.refs]
        self.preheating = options.preheat and any(closed_loop)
        self._reached = [not c for c in closed_loop]
        self._settle_left = options.settle_s
        self.periods = 0  # periods decided so far
        self.start_s: float | None = None if self.preheating else 0.0  # run time the clock started
        self.finished = False

    def set_gains(self, paper: PaperGains | None, model: ModelGains | None) -> None:
        """New gains for every wire, used from the next period on."""
        for w in range(len(self.controllers)):
            self.set_wire_gains(w, paper, model)

    def set_wire_gains(self, w: int, paper: PaperGains | None, model: ModelGains | None) -> None:
        c = self.controllers[w]
        if isinstance(c, PaperController) and paper is not None:
            c.gains = paper
        elif isinstance(c, ModelController) and model is not None:
            c.gains = model
        elif isinstance(c, SegmentedController):
            c.set_gains(paper, model)
        elif isinstance(c, PlannedController) and model is not None:
            c.inner.gains = model  # what it does off the plan

    @property
    def t_traj_s(self) -> float:
        """The trajectory's time at the start of the next period (0 while preheating)."""
        if self.start_s is None:
            return 0.0
        return self.periods * self.period_s - self.start_s

    def next_period(self, readings_C: Sequence[float] | NDArray[np.float64]) -> list[float] | None:
        """The widths (ms) for the period starting now, or None when the run is done."""
        now = self.periods * self.period_s
        if self.preheating:
            for w, r in enumerate(self.refs):
                at_first = r is not None and readings_C[w] >= float(r.T_C[0]) - PREHEAT_REACHED_C
                if at_first and not self._reached[w]:
                    self._reached[w] = True
            if all(self._reached):
                if self._settle_left <= 1e-9:
                    self.preheating = False
                    self.start_s = now
                self._settle_left -= self.period_s
            elif now >= self.options.preheat_max_s:
                raise PreheatTimeout(
                    f"preheat did not reach the first value within {self.options.preheat_max_s:g} s"
                )
        t = self.t_traj_s
        if not self.preheating and t >= self.duration_s - 1e-9:
            self.finished = True
            return None
        widths = [
            c.decide(t, float(readings_C[w])) if r is not None and t < r.duration_s else 0.0
            for w, (c, r) in enumerate(zip(self.controllers, self.refs, strict=True))
        ]
        if self.options.max_width_ms is not None:
            widths = [min(w, self.options.max_width_ms) for w in widths]
        self.periods += 1
        return widths
