"""Headless runs: a trajectory on the simulated rig, as fast as the machine allows.

Once per PWM period each wire's controller reads its RTD and decides a width;
the widths are laid one after another in the period (backend.control.schedule)
and the rig is advanced by that period's ticks in one block.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from smalab.backend import metrics
from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PreheatTimeout, ProgramOptions, RunProgram, WireGains
from smalab.backend.control.schedule import lay_windows, period_ticks
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import RigLimits, Sampled
from smalab.sim.params import RigParams, WireParams
from smalab.sim.rig import Block, SimRig, conversion_ticks, encoder_counts, initial_state

Array = NDArray[np.float64]
T = TypeVar("T", bound=np.generic)


@dataclass(frozen=True)
class RunSetup:
    """How to run: the rig as it is, and what the controller believes of it."""

    rig: RigParams = field(default_factory=RigParams)
    model_wire: WireParams = field(default_factory=WireParams)
    controller: ControllerName = "paper"
    period_ms: float = 200.0
    seed: int = 0
    max_temperature_C: float = 90.0
    preheat: bool = False  # hold the first value until reached, then start the clock
    settle_s: float = 10.0  # after the preheat reaches the first value, s
    preheat_max_s: float = 600.0  # give up a preheat that takes longer, s
    plant: PlantKnowledge | None = None  # what the controller knows (None: the rig's own truth)
    # The widest pulse the controllers may ask for, ms (the instrument's: a tick under its duty
    # limit, Instrument.max_width_ms). None: the period.
    max_width_ms: float | None = None

    def limits(self) -> RigLimits:
        return RigLimits.for_rig(self.rig, self.model_wire, self.max_temperature_C, self.period_ms)

    def plant_knowledge(self) -> PlantKnowledge:
        return self.plant or PlantKnowledge.for_rig(self.rig, self.period_ms)


@dataclass(frozen=True)
class RunResult:
    table: RunTable
    metrics: tuple[metrics.Metrics, ...]
    warnings: tuple[str, ...]


def as_the_loop_reads(end_of_tick: NDArray[T], initial: NDArray[T], rig: RigParams) -> NDArray[T]:
    """Row k as the loop sees it at the start of tick k: the sample of the
    latest RTD conversion before it (the sim driver delivers a frame per
    conversion), or the rig's initial values before the first."""
    conv = conversion_ticks(rig)
    k = np.arange(len(end_of_tick))
    src = (k // conv) * conv - 1
    out = end_of_tick[np.maximum(src, 0)].copy()
    out[src < 0] = initial
    return out


def run(
    refs: Sequence[Sampled | None],
    setup: RunSetup,
    controllers: Sequence[ControllerName] = (),
    *,
    paper_gains: PaperGains | None = None,
    model_gains: ModelGains | None = None,
    wire_gains: Sequence[WireGains | None] = (),
) -> RunResult:
    """Run one sampled trajectory per wire (None: held off) on a fresh simulated rig,
    each wire with its own controller (empty: setup.controller for every wire)
    and gains (None: the controllers' defaults; wire_gains, one per wire, first).

    With setup.preheat, the trajectories' clock stands at 0 (each wire held at
    its first value) until every wire's reading has reached its first value
    and then `settle_s` more; the figures count from then on.
    """
    rig_params = setup.rig
    if len(refs) != rig_params.n_wires:
        raise ValueError(f"{len(refs)} trajectories for {rig_params.n_wires} wires")
    rig = SimRig(rig_params, setup.seed)
    dt = rig_params.tick_s
    per = period_ticks(setup.period_ms, dt)
    options = ProgramOptions(
        setup.controller, setup.preheat, setup.settle_s, setup.preheat_max_s, setup.max_width_ms
    )
    program = RunProgram(
        refs,
        setup.plant_knowledge(),
        options,
        paper_gains=paper_gains,
        model_gains=model_gains,
        controllers=controllers,
        wire_gains=wire_gains,
    )
    blocks: list[tuple[NDArray[np.bool_], Block]] = []
    try:
        while (widths := program.next_period(rig.reading_C)) is not None:
            sw = lay_windows(widths, per, dt * 1000.0)
            blocks.append((sw, rig.step(sw)))
    except PreheatTimeout as exc:
        raise ValueError(str(exc)) from None
    assert program.start_s is not None
    sw_all = np.concatenate([b[0] for b in blocks])
    start = initial_state(rig_params)
    table = RunTable.build(
        t_s=np.arange(len(sw_all), dtype=np.float64) * dt,
        start_s=program.start_s,
        refs=refs,
        switch=sw_all,
        T_meas_C=as_the_loop_reads(
            np.concatenate([b[1].T_meas_C for b in blocks]), start.reading_C, rig_params
        ),
        T_true_C=as_the_loop_reads(np.concatenate([b[1].T_true_C for b in blocks]), start.T_C, rig_params),
        encoder_counts=as_the_loop_reads(
            np.concatenate([b[1].encoder_counts for b in blocks]),
            encoder_counts(start.T_C, rig_params),
            rig_params,
        ),
        period_ticks=per,
        rig=rig_params,
        model_wire=setup.model_wire,
    )
    warnings = tuple(wn for r in refs if r is not None for wn in r.warnings)
    if rig_params.rtd.noise_C == 0:
        warnings += ("RTD noise is off (noise_C = 0): figures are better than any real rig's",)
    return RunResult(table=table, metrics=table.metrics(refs), warnings=warnings)
