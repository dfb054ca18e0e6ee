"""The paper's figures on the simulated rig, with the paper's gains and noise on.

Paper (hardware): steps 0.0551 °C; 6th / 7th order polynomials 0.1472 /
0.1262 °C. The rig is the faithful one of SPEC.md, untuned to these numbers.
"""

import json
from pathlib import Path

import pytest

from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def figure(name: str, controller: str, seed: int, preheat: bool = False) -> float:
    setup = RunSetup(controller=controller, seed=seed, preheat=preheat)  # type: ignore[arg-type]
    ref = sample(parse_json(json.loads((EXAMPLES / name).read_text())), setup.limits())
    m = run([ref], setup).metrics[0]
    assert m.rms_temperature_error_C is not None
    return m.rms_temperature_error_C


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_controller_steps_near_paper(seed: int) -> None:
    rms = figure("steps_paper.json", "paper", seed)
    assert 0.5 * 0.0551 <= rms <= 2.0 * 0.0551


@pytest.mark.parametrize("seed", [0, 1])
def test_paper_controller_6th_order_polynomial_within_2_5x(seed: int) -> None:
    rms = figure("poly6_heating.json", "paper", seed, preheat=True)
    assert rms <= 2.5 * 0.1472


def test_paper_controller_7th_order_polynomial_within_2_5x() -> None:
    assert figure("poly7_heating.json", "paper", 0, preheat=True) <= 2.5 * 0.1262


@pytest.mark.parametrize("seed", [0, 1])
def test_model_controller_beats_the_paper_on_the_same_rig(seed: int) -> None:
    assert figure("steps_paper.json", "model", seed) < min(0.0551, figure("steps_paper.json", "paper", seed))
    assert figure("poly6_heating.json", "model", seed, True) < 0.1472
    assert figure("poly7_heating.json", "model", seed, True) < 0.1262


def test_paper_controller_without_preheat_loses_a_rising_polynomial() -> None:
    # Rule 4 gives only the feed-forward while e > 2 °C, so a profile that rises
    # while the wire is still far below it is never caught (documented).
    assert figure("poly6_heating.json", "paper", 0, preheat=False) > 1.0
