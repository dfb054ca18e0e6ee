"""benchmarks.tracking_floor: its plan is feasible, its bound is a bound, and no run beats it."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks.tracking_floor import LaggedPlant, best_plan, floor_C, window_floor
from smalab.backend import headless
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import parse_json, sample
from smalab.sim.params import RigParams

ROOT = Path(__file__).resolve().parents[2]


def test_the_adjoint_is_the_transpose() -> None:
    plant = LaggedPlant(0.047, 0.3, 0.02)
    rng = np.random.default_rng(0)
    u, r = rng.standard_normal(300), rng.standard_normal(300)
    assert math.isclose(float(plant.forward(u) @ r), float(u @ plant.adjoint(r)), rel_tol=1e-9)


def test_the_plan_stays_in_its_box_and_its_bound_is_below_it() -> None:
    plant = LaggedPlant(0.047, 0.3, 0.02)
    stairs = np.repeat(16.0 + 0.5 * np.arange(5), 100)  # 0.5 °C every 2 s, 10 s
    u, m, lower = best_plan(stairs, plant, 3.0, 3000)
    assert u.min() >= 0.0 and u.max() <= 3.0
    achieved = float(np.sum((m - stairs) ** 2))
    assert 0.0 < lower <= achieved
    assert lower >= 0.9 * achieved  # converged: the gap is small
    # Holding the first value's heating from its equilibrium never moves the reading.
    flat = np.full(200, 16.0)
    _, m_flat, _ = best_plan(flat, plant, 3.0, 3000)
    assert np.allclose(m_flat, flat, atol=1e-3)


def test_no_run_beats_the_floor() -> None:
    """The model controller without noise, at 20 ms, on the 7th-order polynomial, against
    the floor with the fastest heating Eq. 12 allows in any burst (a strict bound)."""
    rig = RigParams()
    th = rig.thermal
    burst = (th.a1_c1 + th.a1_c2) * th.R_ohm * rig.current_A**2
    _, lower, _ = floor_C("poly7_heating.json", rig, burst, 20000)
    quiet = replace(rig, rtd=replace(rig.rtd, noise_C=0.0, quant_C=0.0))
    setup = RunSetup(rig=quiet, controller="model", preheat=True, period_ms=20.0)
    traj = parse_json(json.loads((ROOT / "examples" / "poly7_heating.json").read_text()))
    m = headless.run([sample(traj, setup.limits())], setup).metrics[0]
    assert m.rms_temperature_error_C is not None
    assert m.rms_temperature_error_C >= lower > 0.03


RAMP = {"kind": "polynomial", "coefficients": [38.0, 0.2], "duration_s": 30.0, "sample_s": 2}


def test_the_window_bound_is_below_its_optimum_above_the_burst_bound_and_no_run_beats_it() -> None:
    """Eq. 12's 1 s window (benchmarks.tracking_floor.window_floor): a certified bound
    between the burst-rate relaxation and what the planned controller reaches without noise."""
    rig = RigParams()
    th = rig.thermal
    ref = sample(parse_json(RAMP), RunSetup(rig=rig).limits())
    dt = 1.0 / rig.rtd.conversion_hz
    n = round(ref.duration_s / dt)
    stairs = ref.reference_at(np.arange(n, dtype=np.float64) * dt + 1e-9) - rig.ambient_C
    optimum, lower = window_floor(stairs, rig)
    assert 0.0 < lower <= optimum <= 1.001 * lower  # the dual point is tight
    # Every run of <= 1 s heats no faster than a1(0) allows, so this set is inside the burst box.
    burst = (th.a1_c1 + th.a1_c2) * th.R_ohm * rig.current_A**2
    _, _, burst_lower = best_plan(stairs, LaggedPlant(th.a2_per_s, rig.rtd.lag_s, dt), burst, 20000)
    assert lower >= 0.99 * burst_lower
    quiet = replace(rig, rtd=replace(rig.rtd, noise_C=0.0, quant_C=0.0))
    setup = RunSetup(rig=quiet, controller="planned", preheat=True, period_ms=20.0)
    m = headless.run([sample(parse_json(RAMP), setup.limits())], setup).metrics[0]
    assert m.rms_temperature_error_C is not None
    assert m.rms_temperature_error_C >= math.sqrt(lower / n)
