"""The thermal identification done headless on the simulated rig, for tests and
benchmarks: each planned segment on a fresh SimRig, fitted by
backend.calibration.thermal_fit. Kept outside backend/calibration/ so that the
calibration code never imports the simulated rig (an import-linter contract)."""

from __future__ import annotations

import numpy as np

from smalab.backend.calibration.thermal_plan import PlanSegment, SegmentPattern, segment_switch
from smalab.backend.calibration.thermal_segment import Array, SegmentFit, fit_segment
from smalab.sim.params import RigParams
from smalab.sim.rig import SimRig, conversion_ticks


def run_segment_on_sim(pattern: SegmentPattern, rig: RigParams, seed: int) -> tuple[Array, Array]:
    """Run one segment on a fresh SimRig (at rest at ambient, wire 0 driven).

    Returns (t_s, T_C): the fresh RTD readings at the conversion instants only, t_s
    being the end of the tick the conversion completed in (the sim's convention).
    """
    if abs(rig.tick_s - pattern.tick_s) > 1e-12:
        raise ValueError("the pattern's tick must be the rig's")
    sim = SimRig(rig, seed)
    sw = np.zeros((pattern.switch.size, rig.n_wires), dtype=np.bool_)
    sw[:, 0] = pattern.switch
    block = sim.step(sw)
    conv = conversion_ticks(rig)
    i = np.arange(conv - 1, pattern.switch.size, conv)
    t = np.asarray((i + 1) * rig.tick_s, dtype=np.float64)
    return t, np.asarray(block.T_meas_C[i, 0], dtype=np.float64)


def fit_plan_on_sim(
    rig: RigParams,
    plan: list[PlanSegment],
    seed_base: int,
    *,
    period_ms: float = 200.0,
    idle_s: float = 3.0,
    hold_s: float = 60.0,
    cool_s: float = 15.0,
) -> list[SegmentFit]:
    """The identification done headless: each planned segment on a fresh SimRig
    (seed seed_base + its index), fitted with its own switch-on and switch-off."""
    fits = []
    for i, seg in enumerate(plan):
        pat = segment_switch(seg.pulse_width_ms, period_ms, rig.current_A, idle_s, hold_s, cool_s, rig.tick_s)
        t, T = run_segment_on_sim(pat, rig, seed_base + i)
        fits.append(
            fit_segment(
                t,
                T,
                pat.t_on_s,
                pat.x_A2,
                t_off_s=pat.t_off_s,
                pulse_width_ms=pat.pulse_width_ms,
                period_ms=pat.period_ms,
            )
        )
    return fits
