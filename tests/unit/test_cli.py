"""`smalab simulate` as a user runs it: a real process, real files."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smalab.backend import metrics

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def smalab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "smalab.backend.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_simulate_json_and_csv(tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    p = smalab("simulate", str(EXAMPLES / "steps_paper.json"), "--seed", "3", "--json", "--csv", str(out))
    assert p.returncode == 0, p.stderr
    fig = json.loads(p.stdout)
    assert fig["kind"] == "steps" and fig["steps_reached"] == 6
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    for col in ("t_s", "T_ref_C", "T_meas_C", "T_true_C", "width_ms", "strain_model", "strain_measured"):
        assert col in rows[0]
    assert len(rows) == 300 / 0.002  # one row per 2 ms tick
    assert float(rows[1]["t_s"]) - float(rows[0]["t_s"]) == pytest.approx(0.002)
    # The figure can be recomputed from the CSV alone.
    data = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    again = metrics.compute(
        "steps",
        data["t_s"],
        data["T_ref_C"],
        data["T_meas_C"],
        data["T_true_C"],
        data["strain_model"],
        data["strain_measured"],
        np.arange(6) * 50.0,
        0.002,
    )
    assert again.rms_temperature_error_C == pytest.approx(fig["rms_temperature_error_C"], rel=1e-3)


def test_simulate_is_deterministic_for_a_seed() -> None:
    a = smalab("simulate", str(EXAMPLES / "poly6_heating.json"), "--json", "--seed", "5", "--preheat")
    b = smalab("simulate", str(EXAMPLES / "poly6_heating.json"), "--json", "--seed", "5", "--preheat")
    assert a.returncode == 0 and a.stdout == b.stdout


def test_simulate_text_output_and_csv_input() -> None:
    p = smalab("simulate", str(EXAMPLES / "strain_ramp.csv"), "--controller", "model")
    assert p.returncode == 0, p.stderr
    assert "rms_temperature_error_C" in p.stdout and "rms_strain_error" in p.stdout


def test_noise_zero_is_never_silent() -> None:
    p = smalab("simulate", str(EXAMPLES / "steps_paper.json"), "--noise", "0", "--json")
    assert p.returncode == 0
    assert "noise is off" in p.stderr
    assert any("noise is off" in w for w in json.loads(p.stdout)["warnings"])


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        (None, [], "no such file"),
        ("{not json", [], "not valid JSON"),
        ('{"kind": "steps", "steps": [{"T_C": 40, "hold_s": 5}], "extra": 1}', [], "extra"),
        ('{"kind": "steps", "steps": [{"T_C": 100, "hold_s": 5}]}', [], "limit"),
        ("t_s,T_C\n0,40\n1,x\n", [], "line 3"),
        ('{"kind": "open_loop", "width_ms": 10, "duration_s": 1}', ["--seed", "x"], "--seed"),
        ('{"kind": "open_loop", "width_ms": 10, "duration_s": 1}', ["--noise", "-1"], "--noise"),
        ('{"kind": "open_loop", "width_ms": 10, "duration_s": 1}', ["--ambient", "nan"], "--ambient"),
        ('{"kind": "open_loop", "width_ms": 10, "duration_s": 1}', ["--controller", "magic"], "--controller"),
    ],
)
def test_bad_input_one_line_exit_2(
    tmp_path: Path, content: str | None, args: list[str], message: str
) -> None:
    path = tmp_path / ("t.csv" if content and content.startswith("t_s") else "t.json")
    if content is not None:
        path.write_text(content)
    p = smalab("simulate", str(path), *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smalab: error:"), p.stderr
    assert message in lines[0]
    assert "Traceback" not in p.stderr


def test_simulate_takes_the_pwm_period() -> None:
    """--period-ms reaches the run (the model controller tracks the steps closer at 20 ms),
    and a period a rig file would refuse is refused in words."""
    figures = {}
    for period in ("20", "200"):
        p = smalab("simulate", str(EXAMPLES / "steps_paper.json"), "--controller", "model", "--json",
                   "--period-ms", period)  # fmt: skip
        assert p.returncode == 0, p.stderr
        figures[period] = json.loads(p.stdout)["rms_temperature_error_C"]
    assert figures["20"] < figures["200"] - 0.002, figures
    for bad in ("10", "25", "2000"):
        p = smalab("simulate", str(EXAMPLES / "steps_paper.json"), "--period-ms", bad)
        assert p.returncode == 2 and "--period-ms must be a whole number of 2 ms ticks" in p.stderr
