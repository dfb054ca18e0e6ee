"""The `model` controller's aim past a small step of the reference (the kick)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.backend import headless
from smalab.backend.control.model import ModelGains, ModelState, model_step
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import parse_json, sample
from smalab.sim.params import ThermalParams

ROOT = Path(__file__).resolve().parents[2]


def _aim(gains: ModelGains, T_d_ahead_C: float, T_d_before_C: float) -> float:
    # A started state at the reference, so only the aim differs between calls.
    state = ModelState(T_hat_C=50.0, m_hat_C=50.0, x_prev_A2=1.2)
    _, terms = model_step(
        state,
        gains,
        T_meas_C=50.0,
        T_d_now_C=50.0,
        T_d_ahead_C=T_d_ahead_C,
        T_d_before_C=T_d_before_C,
        ambient_C=22.0,
        current_A=2.0,
        period_ms=20.0,
        sensor_lag_s=0.3,
        th=ThermalParams(),
    )
    return terms.aim_C - terms.integral_C


def test_a_small_step_is_aimed_past_and_a_large_one_is_not() -> None:
    g = ModelGains(kick_gain=0.5, kick_max_step_C=1.5, max_rate_C_per_s=1000.0)  # no rate limit here
    # A 2 s sample's step: aimed past by half of it.
    assert _aim(g, 50.4, 50.0) == pytest.approx(50.4 + 0.5 * 0.4, abs=1e-12)
    assert _aim(g, 50.4, 50.4) == 50.4  # no step inside the window
    assert _aim(g, 55.0, 50.0) == 55.0  # a set-point change: aimed at, not past
    assert _aim(replace(g, kick_gain=0.0), 50.4, 50.0) == 50.4


def test_the_kick_changes_the_run_and_keeps_the_steps_as_they_were() -> None:
    def run(name: str, kick: float, preheat: bool) -> headless.RunResult:
        setup = RunSetup(controller="model", seed=3, preheat=preheat, period_ms=20.0)
        traj = parse_json(json.loads((ROOT / "examples" / name).read_text()))
        return headless.run([sample(traj, setup.limits())], setup, model_gains=ModelGains(kick_gain=kick))

    kicked, plain = run("poly7_heating.json", 0.3, True), run("poly7_heating.json", 0.0, True)
    assert not np.array_equal(kicked.table.switch, plain.table.switch)
    # The paper's steps (5 °C) are larger than kick_max_step_C: the kick never applies.
    steps_kicked, steps_plain = run("steps_paper.json", 0.3, False), run("steps_paper.json", 0.0, False)
    assert np.array_equal(steps_kicked.table.switch, steps_plain.table.switch)
