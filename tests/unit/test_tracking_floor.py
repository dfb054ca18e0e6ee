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


def _real_point(w_ticks: np.ndarray, stairs: np.ndarray, rig: RigParams, off: dict[str, int]) -> np.ndarray:
    """window_problem's x for a real switching sequence (whole-tick widths per 20 ms step,
    from an empty window): its heat and on-share per step, the states by the relaxation's
    own recursions."""
    from smalab.backend.control.heating_plan import PlanModel, a1

    ref = sample(parse_json(RAMP), RunSetup(rig=rig, period_ms=20.0).limits())
    pm = PlanModel(
        ref,
        ambient_C=rig.ambient_C,
        current_A=rig.current_A,
        period_ms=20.0,
        sensor_lag_s=rig.rtd.lag_s,
        th=rig.thermal,
        start_C=None,
    )
    s, xbar, _, _ = pm.simulate(w_ticks)
    u = rig.thermal.R_ohm * rig.current_A**2 * s * a1(xbar, rig.thermal)
    n = len(stairs)
    h = u.reshape(n, pm.tpp).mean(axis=1)  # °C/s over each 20 ms step
    S = s.reshape(n, pm.tpp).mean(axis=1)
    th, dt = rig.thermal, 0.02
    alpha = math.exp(-th.a2_per_s * dt)
    g = math.exp(-dt / rig.rtd.lag_s)
    T, m = np.empty(n + 1), np.empty(n + 1)
    T[0] = m[0] = stairs[0]
    for j in range(n):
        T[j + 1] = alpha * T[j] + (1 - alpha) / th.a2_per_s * h[j]
        m[j + 1] = g * m[j] + (1 - g) * T[j + 1]
    x = np.zeros(off["nv"])
    x[off["h"] : off["S"]] = h
    x[off["S"] : off["T"]] = S
    x[off["T"] : off["m"]] = T
    x[off["m"] : off["CS"]] = m
    x[off["CS"] : off["CH"]] = np.r_[0.0, np.cumsum(S)]
    x[off["CH"] :] = np.r_[0.0, np.cumsum(h * dt)]
    return x


def test_the_charged_relaxation_holds_every_real_sequence_and_is_tighter() -> None:
    """charge_before's cuts (each run charged with the window's power before it, and each
    step's heat bounded from below) hold for real switching sequences: bursts after
    silence, full power held, random widths; so its optimum is still a lower bound, and it
    is at least the plain relaxation's."""
    from benchmarks.tracking_floor import window_problem

    rig = RigParams()
    ref = sample(parse_json(RAMP), RunSetup(rig=rig).limits())
    n = round(ref.duration_s / 0.02)
    stairs = ref.reference_at(np.arange(n, dtype=np.float64) * 0.02 + 1e-9) - rig.ambient_C
    A, b, n_eq, off = window_problem(stairs, rig, charge_before=True)
    rng = np.random.default_rng(5)
    bursts = np.where((np.arange(n) % 100) < 20, 10.0, 0.0)  # 0.4 s on, 1.6 s off
    for w in (bursts, np.full(n, 10.0), rng.integers(0, 11, n).astype(np.float64), np.roll(bursts, 37)):
        x = _real_point(w, stairs, rig, off)
        r = A @ x - b
        assert np.max(np.abs(r[:n_eq])) < 1e-9
        assert np.max(r[n_eq:]) < 1e-9, int(np.argmax(r[n_eq:]))
    plain, _ = window_floor(stairs, rig)
    charged, lower = window_floor(stairs, rig, charge_before=True)
    assert charged >= plain * (1 - 1e-6)
    assert 0.0 < lower <= charged * (1 + 1e-6)
