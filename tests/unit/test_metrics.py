"""The paper's figures of merit (backend.metrics) on hand-made arrays and on real runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from smalab.backend import metrics
from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TICK_S = 0.002


def _compute(
    kind: str, t: np.ndarray, ref: np.ndarray, meas: np.ndarray, starts: np.ndarray
) -> metrics.Metrics:
    zeros = np.zeros_like(meas)
    return metrics.compute(kind, t, ref, meas, meas, zeros, zeros, starts, TICK_S)


def test_a_wire_starting_just_above_a_rising_trajectory_counts_from_the_start() -> None:
    # A 7th-order run in a 30 °C room started at 38.17 °C against a first value of
    # 38.0 °C and reported null; its real error is 0.17 °C.
    t = np.arange(5000) * TICK_S
    ref = 38.0 + 0.1 * t
    meas = ref + 0.17
    m = _compute("polynomial", t, ref, meas, np.zeros(1))
    assert m.rms_temperature_error_C is not None
    assert abs(m.rms_temperature_error_C - 0.17) < 1e-9
    assert m.counted_s == len(t) * TICK_S


def test_a_wire_starting_below_counts_from_where_it_reaches_the_first_value() -> None:
    t = np.arange(1000) * TICK_S
    ref = np.full(1000, 40.0)
    meas = np.where(np.arange(1000) < 400, 30.0, 40.1)
    m = _compute("table", t, ref, meas, np.zeros(1))
    assert m.counted_s == 600 * TICK_S
    assert m.rms_temperature_error_C is not None and abs(m.rms_temperature_error_C - 0.1) < 1e-9


def test_a_step_whose_first_tick_reads_the_previous_set_point_is_still_counted() -> None:
    # The step at 1 s: its first tick's time is a float sum a hair below 1 s, so the
    # table's reference there still reads the previous set-point (40 °C, not 45 °C).
    t = np.arange(1000) * TICK_S
    t[500] = 1.0 - 3e-14
    ref = np.where(np.arange(1000) < 501, 40.0, 45.0)
    meas = np.where(np.arange(1000) < 700, 40.0, 45.0)
    m = _compute("steps", t, ref, meas, np.array([0.0, 1.0]))
    assert (m.steps_reached, m.steps_total) == (2, 2)
    assert m.rms_temperature_error_C == 0.0


def test_the_model_controller_reaches_every_step_with_preheat() -> None:
    # Before the fix: 5 of 6 steps reached, the last one out of the RMS (seed 0).
    traj = parse_json(json.loads((EXAMPLES / "steps_paper.json").read_text()))
    setup = RunSetup(controller="model", preheat=True, seed=0)
    result = run([sample(traj, setup.limits())], setup)
    m = result.metrics[0]
    assert (m.steps_reached, m.steps_total) == (6, 6)
    table = result.table
    # Every step's first tick reads its own set-point.
    for start, value in zip((50.0, 100.0, 150.0, 200.0, 250.0), (40.0, 45.0, 50.0, 55.0, 60.0), strict=True):
        k = int(np.searchsorted(table.t_traj_s, start - 1e-9))
        assert table.T_ref_C[k, 0] == value
