"""Autotuning (backend.tuning) and `smalab tune` on the batch simulator."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pytest

from smalab.backend.cli import main
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import Sampled, parse_json, sample
from smalab.backend.tuning import TuneRequest, Uncertainty, draw_rigs, tune

ROOT = Path(__file__).resolve().parents[2]


def _ref(name: str, **changes: object) -> Sampled:
    data = json.loads((ROOT / "examples" / name).read_text())
    data.update(changes)
    return sample(parse_json(data), RunSetup().limits())


def test_the_found_gains_are_no_worse_than_the_current_on_the_same_draws() -> None:
    ref = _ref("poly6_heating.json")
    req = TuneRequest(
        (ref,), controller="paper", budget=16, robust=2, seed=3, holdout=(_ref("steps_paper.json"),)
    )
    seen: list[tuple[int, int, float]] = []
    res = tune(req, progress=lambda done, budget, best: seen.append((done, budget, best)))
    # The current gains are in the first population, so the best can only be as good or better.
    assert res.objective_found <= res.objective_current + 1e-12
    assert res.evaluations >= 16 and seen and seen[-1][1] == 16
    assert [b for _, _, b in seen] == sorted((b for _, _, b in seen), reverse=True)
    assert res.found.worst_C >= res.found.median_C > 0
    assert res.holdout_found is not None and res.holdout_current is not None
    assert res.provenance["budget"] == 16 and res.provenance["robust"] == 2 and res.provenance["seed"] == 3
    preset = res.preset("tuned")
    assert preset["gains"]["kp"] == res.gains["kp"] and preset["provenance"]["objective"] == "rms"
    # Deterministic for a seed.
    again = tune(req)
    assert again.gains == res.gains and again.objective_found == res.objective_found


def test_plant_draws_follow_the_uncertainty() -> None:
    rig = RunSetup().rig
    unc = Uncertainty(ambient_sd_C=1.0, a2_sd_per_s=0.005, lag_sd_s=0.0, a1_rel_sd=0.0)
    rigs = draw_rigs(rig, unc, 201, seed=1)
    assert rigs[0] == rig  # draw 0 is the nominal rig: K = 1 tunes for it
    ambients = [r.ambient_C for r in rigs[1:]]
    assert abs(sum(ambients) / 200 - rig.ambient_C) < 0.3
    assert all(r.rtd.lag_s == rig.rtd.lag_s and r.thermal.a1_c1 == rig.thermal.a1_c1 for r in rigs)
    assert len({r.thermal.a2_per_s for r in rigs}) == 201
    cal = Uncertainty.from_calibration(
        {
            "ambient_sd_C": 0.01,
            "a2_sd_per_s": 1e-4,
            "lag_sd_s": 0.002,
            "a1_sd": {"c1": 0.1, "k2_per_A2": 0.0},
        },
        4,
    )
    assert cal.a1_sd == {"a1_c1": 0.1} and cal.source == "calibration version 4"


def test_bad_requests_are_refused() -> None:
    ref = _ref("poly6_heating.json")
    with pytest.raises(ValueError, match="budget"):
        TuneRequest((ref,), budget=0)
    with pytest.raises(ValueError, match="objective"):
        TuneRequest((ref,), objective="fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least one trajectory"):
        TuneRequest(())


def test_smalab_tune_prints_the_gains_and_saves_a_preset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = tmp_path / "short.json"
    data = json.loads((ROOT / "examples" / "poly6_heating.json").read_text())
    short.write_text(json.dumps(data))
    preset = tmp_path / "preset.json"
    code = main(
        [
            "tune",
            str(short),
            "--controller",
            "model",
            "--budget",
            "8",
            "--objective",
            "rms+energy",
            "--holdout",
            str(ROOT / "examples" / "steps_paper.json"),
            "--save",
            str(preset),
        ]  # fmt: skip
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "found gains:" in out and "held out, found" in out
    saved = json.loads(preset.read_text())
    assert saved["controller"] == "model" and set(saved["gains"]) >= {"lead_s", "ki_per_s"}
    assert saved["provenance"]["objective"] == "rms+energy" and saved["provenance"]["budget"] == 8
    assert main(["tune", str(short), "--budget", "0"]) == 2
    assert "budget must be" in capsys.readouterr().err


def test_a_stop_acts_within_a_generation_and_its_batches_are_bounded() -> None:
    """A first generation of many gain sets x trajectories x draws went to the batch simulator
    as one call: memory grew without bound and a stop waited for the whole generation."""
    from smalab.backend import tuning
    from smalab.backend.batch_members import Member, MemberResult
    from smalab.backend.sweep_runners import LocalRunner

    class Counting(LocalRunner):
        def __init__(self) -> None:
            super().__init__()
            self.calls: list[int] = []

        def run(self, members: Sequence[Member], *, tables: bool = False) -> list[MemberResult]:
            self.calls.append(len(members))
            return super().run(members, tables=tables)

    ref = sample(parse_json({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 4}]}), RunSetup().limits())
    runner = Counting()
    # The first generation: 15 x 4 gain sets x 16 draws = 960 runs, four chunks.
    req = TuneRequest((ref,), controller="paper", budget=4000, robust=16, seed=1)
    # Stop once two chunks of the first generation have run.
    res = tune(req, runner, should_stop=lambda: len(runner.calls) >= 2)
    assert res.stopped and res.evaluations == 0  # no generation finished
    assert max(runner.calls) <= tuning.CHUNK_RUNS
    assert runner.calls[:2] == [tuning.CHUNK_RUNS, tuning.CHUNK_RUNS]
    assert res.found.median_C > 0  # the result is the current (x0) gains, evaluated
