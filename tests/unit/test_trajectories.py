"""The trajectory format, sampling, and every refusal (with the time and value named)."""

import math
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.trajectories import (
    RigLimits,
    TrajectoryError,
    parse_csv,
    parse_json,
    sample,
)
from smalab.sim import constitutive
from smalab.sim.params import WireParams

LIM = RigLimits()
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def sampled(data: dict):
    return sample(parse_json(data), LIM)


def test_steps_sample_as_zero_order_hold() -> None:
    s = sampled({"kind": "steps", "steps": [{"T_C": 32, "hold_s": 50}, {"T_C": 40, "hold_s": 30}]})
    assert s.duration_s == 80.0
    assert s.t_s.tolist() == [0.0, 50.0]
    assert s.reference_at(np.array([0.0, 49.9, 50.0, 79.0])).tolist() == [32, 32, 40, 40]


def test_polynomial_sampled_every_2_s() -> None:
    s = sampled({"kind": "polynomial", "coefficients": [40, 0.1, -0.0002], "duration_s": 60, "sample_s": 2})
    assert len(s.t_s) == 30
    t = s.t_s[7]
    assert s.T_C[7] == pytest.approx(40 + 0.1 * t - 0.0002 * t * t)
    assert s.reference_at(t + 1.9) == pytest.approx(s.T_C[7])


def test_table_interpolated_and_sampled() -> None:
    s = sampled({"kind": "table", "t_s": [0, 10, 20], "values": [40, 45, 45], "sample_s": 2})
    assert s.T_C.tolist() == pytest.approx([40, 41, 42, 43, 44, 45, 45, 45, 45, 45])


def test_strain_table_goes_through_the_inverse_model() -> None:
    s = sampled({"kind": "table", "variable": "strain", "t_s": [0, 20], "values": [0.015, 0.010]})
    expected = constitutive.temperature_for_strain(np.linspace(0.015, 0.010, 11)[:-1], 0.0, WireParams())
    np.testing.assert_allclose(s.T_C, expected)
    assert s.strain is not None and s.strain[0] == pytest.approx(0.015)


def test_open_loop() -> None:
    s = sampled({"kind": "open_loop", "width_ms": 100, "duration_s": 300})
    assert s.open_loop_width_ms == 100 and s.duration_s == 300


def test_csv_tables() -> None:
    t = parse_csv("t_s,T_C\n0,40\n10,42\n\n20,44\n")
    assert t.variable == "temperature" and t.values == [40, 42, 44]
    t = parse_csv("t_s,strain\n0,0.015\n20,0.012\n")
    assert t.variable == "strain"


def test_examples_all_sample() -> None:
    for path in EXAMPLES.glob("*.json"):
        import json

        sample(parse_json(json.loads(path.read_text())), LIM)
    sample(parse_csv((EXAMPLES / "strain_ramp.csv").read_text()), LIM)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kind": "steps", "steps": [{"T_C": float("nan"), "hold_s": 5}]}, "T_C"),
        ({"kind": "steps", "steps": [{"T_C": math.inf, "hold_s": 5}]}, "T_C"),
        ({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 0}]}, "hold_s"),
        ({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5, "colour": "red"}]}, "colour"),
        ({"kind": "steps", "steps": [], "x": 1}, "x"),
        ({"kind": "spiral"}, "kind"),
        ({"kind": "polynomial", "coefficients": [40], "duration_s": -1}, "duration_s"),
        ({"kind": "polynomial", "coefficients": [40], "duration_s": 10, "sample_s": 0}, "sample_s"),
        ({"kind": "open_loop", "width_ms": -5, "duration_s": 10}, "width_ms"),
    ],
)
def test_schema_refusals(data: dict, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        parse_json(data)


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (
            {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}, {"T_C": 15, "hold_s": 5}]},
            ["15", "t = 5 s", "ambient"],
        ),
        (
            {"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}, {"T_C": 95, "hold_s": 5}]},
            ["95", "t = 5 s", "limit"],
        ),
        (
            {"kind": "polynomial", "coefficients": [40, 2.0], "duration_s": 10},
            ["heating rate 2", "t = 0 s", "quasi-static"],
        ),
        (
            {"kind": "table", "t_s": [0, 20, 22], "values": [40, 60, 45]},
            ["cooling from 60", "to 45", "t = 20 s", "passive"],
        ),
        (
            {"kind": "table", "variable": "strain", "t_s": [0, 10], "values": [0.015, 0.03]},
            ["strain 0.021", "t = 4 s", "recover"],
        ),
        (
            {"kind": "table", "variable": "strain", "t_s": [0, 10], "values": [0.015, -0.001]},
            ["strain -0.001"],
        ),
        (
            {"kind": "table", "variable": "strain", "t_s": [0, 10], "values": [0.015, 0.005]},
            ["strain rate 0.001", "t = 0 s", "quasi-static"],
        ),
        ({"kind": "polynomial", "coefficients": [40] + [0] * 13, "duration_s": 10}, ["degree 13", "12"]),
        ({"kind": "polynomial", "coefficients": [40], "duration_s": 3e6, "sample_s": 2}, ["1500000 samples"]),
        ({"kind": "table", "t_s": [0, 10], "values": [40]}, ["2 times but 1 values"]),
        ({"kind": "table", "t_s": [0, 10, 5], "values": [40, 41, 42]}, ["increase", "t = 5 s"]),
        ({"kind": "table", "t_s": [1, 10], "values": [40, 41]}, ["start at t = 0"]),
        ({"kind": "open_loop", "width_ms": 250, "duration_s": 10}, ["250 ms", "period"]),
        (
            {"kind": "table", "variable": "strain", "t_s": [0, 30], "values": [0.0100, 0.0]},
            ["strain 0", "t = 30 s", "no finite temperature"],
        ),
    ],
)
def test_validation_refusals_name_time_and_value(data: dict, words: list[str]) -> None:
    with pytest.raises(TrajectoryError) as info:
        sampled(data)
    for w in words:
        assert w in str(info.value)


def test_allow_fast_lifts_the_quasi_static_limit_only() -> None:
    fast = {"kind": "polynomial", "coefficients": [40, 2.0], "duration_s": 10, "allow_fast": True}
    assert sampled(fast).T_C[-1] == pytest.approx(56.0)  # the last sample starts at t = 8 s
    with pytest.raises(TrajectoryError, match="passive"):
        sampled({"kind": "table", "t_s": [0, 2], "values": [60, 40], "allow_fast": True})


def test_big_step_warns_but_runs() -> None:
    s = sampled({"kind": "steps", "steps": [{"T_C": 70, "hold_s": 50}]})
    assert s.warnings and "quasi-static" in s.warnings[0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("time,T\n0,40\n", "header"),
        ("t_s,T_C\n0,40\n1,abc\n", "line 3"),
        ("t_s,T_C\n0,40,3\n", "line 2"),
        ("t_s,T_C\n", "no rows"),
        ("t_s,T_C\n0,nan\n", "values"),
    ],
)
def test_csv_refusals(text: str, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        parse_csv(text)


def test_open_loop_segments_run_one_after_another() -> None:
    from smalab.backend.control.controllers import OpenLoop

    s = sampled(
        {
            "kind": "open_loop",
            "segments": [{"width_ms": 0, "duration_s": 5}, {"width_ms": 40, "duration_s": 10}],
        }
    )
    assert s.duration_s == 15 and s.open_loop_schedule == ((0.0, 0.0), (5.0, 40.0))
    c = OpenLoop(s.open_loop_width_ms or 0.0, s.open_loop_schedule)
    assert [c.decide(t, 22.0) for t in (0.0, 4.8, 5.0, 14.8)] == [0.0, 0.0, 40.0, 40.0]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kind": "open_loop", "width_ms": 10}, "give width_ms and duration_s"),
        ({"kind": "open_loop", "width_ms": 10, "duration_s": 5, "segments": [{"width_ms": 1,
          "duration_s": 1}]}, "not both"),
        ({"kind": "open_loop", "segments": []}, "at least 1 item"),
    ],
)  # fmt: skip
def test_open_loop_form_refusals(data: dict, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        parse_json(data)


def test_an_open_loop_segment_wider_than_the_period_is_named() -> None:
    with pytest.raises(TrajectoryError, match=r"segment 2 \(t = 5 s\): width 250 ms"):
        sampled(
            {
                "kind": "open_loop",
                "segments": [{"width_ms": 0, "duration_s": 5}, {"width_ms": 250, "duration_s": 5}],
            }
        )


def test_the_program_keeps_widths_under_the_duty_limit() -> None:
    from smalab.backend.control.controllers import PlantKnowledge
    from smalab.backend.control.program import ProgramOptions, RunProgram

    s = sampled({"kind": "open_loop", "width_ms": 200, "duration_s": 10})
    free = RunProgram([s], PlantKnowledge(), ProgramOptions())
    capped = RunProgram([s], PlantKnowledge(), ProgramOptions(max_width_ms=178.0))
    assert free.next_period([22.0]) == [200.0]  # full power asked for
    assert capped.next_period([22.0]) == [178.0]  # 0.89 of the period: under a 0.9 duty limit
