"""One wire of an antagonistic pair in a run: its planned program, heating segment by segment.

The joint planner (backend/planning/planner.py) gives each wire a temperature
program that is NaN where the wire is off. The wire's controller (today's
`paper` or `model`) runs only inside each heating segment, a fresh one per
segment (as the headless joint run does, backend/planning/joint_run.py), so
nothing one segment wound up carries into the next after the wire has cooled;
off, the width is 0. The loop's guard (backend/loop/joint_guard.py) still
decides each period whether the wire may be heated at all.
"""

from __future__ import annotations

import math

import numpy as np

from smalab.backend.control.controllers import (
    Controller,
    ControllerName,
    ModelController,
    PaperController,
    PlantKnowledge,
)
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.trajectories import Sampled


def segments(T_C: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index runs where the program is finite (one heating segment each)."""
    on = np.isfinite(T_C)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


class SegmentedController:
    """A planned program (NaN: off) run by a fresh `paper` or `model` controller per segment."""

    def __init__(self, kind: ControllerName, ref: Sampled, plant: PlantKnowledge) -> None:
        self.name: str = kind
        self.kind: ControllerName = kind
        self.ref = ref
        self.plant = plant
        self.paper: PaperGains | None = None
        self.model: ModelGains | None = None
        self._segments = segments(ref.T_C)
        self._current: Controller | None = None
        self._segment: int | None = None

    def set_gains(self, paper: PaperGains | None, model: ModelGains | None) -> None:
        """Gains for the segment running and those to come."""
        self.paper, self.model = paper or self.paper, model or self.model
        c = self._current
        if isinstance(c, PaperController) and paper is not None:
            c.gains = paper
        elif isinstance(c, ModelController) and model is not None:
            c.gains = model

    def _make(self, a: int, b: int) -> Controller:
        t, T = self.ref.t_s[a:b], self.ref.T_C[a:b]
        step = float(t[1] - t[0]) if len(t) > 1 else self.plant.period_ms / 1000.0
        seg = Sampled(
            kind="table", name=None, duration_s=float(t[-1] - t[0]) + step, t_s=t.copy(), T_C=T.copy()
        )
        if self.kind == "model":
            return ModelController(seg, self.plant, self.model)
        return PaperController(seg, self.plant, self.paper)

    def decide(self, t_s: float, T_meas_C: float) -> float:
        i = int(np.searchsorted(self.ref.t_s, t_s + 1e-9, side="right")) - 1
        if i < 0 or i >= len(self.ref.T_C) or not math.isfinite(float(self.ref.T_C[i])):
            self._current, self._segment = None, None
            return 0.0
        k = next(n for n, (a, b) in enumerate(self._segments) if a <= i < b)
        if k != self._segment:
            self._current, self._segment = self._make(*self._segments[k]), k
        assert self._current is not None
        return self._current.decide(t_s, T_meas_C)

    def terms(self) -> dict[str, float | str]:
        return self._current.terms() if self._current is not None else {"off": "planned off"}
