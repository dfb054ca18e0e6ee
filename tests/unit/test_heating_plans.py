"""A run's heating plans on the instrument (backend/instrument/heating_plans.py): which wires are
planned, what is refused in words, and that the loop's side builds the planned controller from a
plan given to it and never plans itself."""

from __future__ import annotations

import pytest

from smalab.backend.control import controllers
from smalab.backend.control.controllers import PlannedController, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions, RunProgram
from smalab.backend.errors import Invalid
from smalab.backend.headless import RunSetup
from smalab.backend.instrument import heating_plans as hp
from smalab.backend.loop import messages as m
from smalab.backend.trajectories import parse_json, sample

LIMITS = RunSetup().limits()
RAMP = sample(parse_json({"kind": "polynomial", "coefficients": [30.0, 0.5], "duration_s": 10.0}), LIMITS)
STEPS = sample(parse_json({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 10}]}), LIMITS)
LONG = sample(parse_json({"kind": "polynomial", "coefficients": [30.0, 0.05], "duration_s": 301.0}), LIMITS)


def test_only_planned_wires_with_a_plan_to_make_are_planned() -> None:
    assert hp.planned_wires(["planned", "planned", "model", "planned"], [RAMP, STEPS, RAMP, None]) == [0]


def test_a_trajectory_over_the_limit_is_refused_in_words() -> None:
    with pytest.raises(
        Invalid, match=r"wire 1: the planned controller plans trajectories up to 300 s .*301 s"
    ):
        hp.check(["model", "planned"], [LONG, LONG])
    hp.check(["model"], [LONG])  # not planned: no limit


def test_the_estimate_grows_with_the_trajectory_as_measured() -> None:
    assert hp.estimate_s([RAMP]) == pytest.approx(hp.WORKER_START_S + 1.0)
    assert hp.estimate_s([LONG]) == pytest.approx(hp.WORKER_START_S + 0.28 * 301 - 22)


def test_the_loop_builds_the_planned_controller_from_the_plan_given_never_plans(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    plant = PlantKnowledge(period_ms=200.0)
    plan = PlannedController(RAMP, plant, preheat=False, max_width_ms=178.0).plan
    assert plan is not None and float(plan.width_ms.max()) <= 178.0 + 1e-9  # planned within the clamp

    def no(*_a: object, **_k: object) -> None:
        raise AssertionError("planned in the loop")

    monkeypatch.setattr(controllers, "plan_heating", no)
    opts = ProgramOptions(max_width_ms=178.0)
    prog = RunProgram([RAMP, STEPS], plant, opts, controllers=("planned", "planned"), plans=(plan, None))
    c = prog.controllers[0]
    assert isinstance(c, PlannedController) and c.plan is plan
    widths = prog.next_period([22.0, 22.0])
    assert widths is not None and all(0.0 <= w <= 178.0 for w in widths)
    cmd = m.StartRun(1, (RAMP, STEPS), opts, PaperGains(), ModelGains(), controllers=("planned", "planned"))
    assert cmd.unplanned() == [0]  # the loop refuses it: wire 0's plan is missing
    assert (
        m.StartRun(
            1, (RAMP,), opts, PaperGains(), ModelGains(), controllers=("planned",), plans=(plan,)
        ).unplanned()
        == []
    )


def test_a_plan_that_predicts_a_poor_figure_says_so_with_the_run() -> None:
    """A 30 °C/s ramp's plan predicted 29 °C RMS and the run ended complete with no word (attack
    review): the plan's record now warns; a plan that tracks does not."""
    import numpy as np

    from smalab.backend.control.heating_plan import HeatingPlan

    def plan(rms_C: float) -> HeatingPlan:
        z = np.zeros(3)
        return HeatingPlan(period_s=0.2, width_ms=z, T_true_C=z, T_lagged_C=z, power_hist=z, rms_C=rms_C)

    poor = hp.provenance(plan(29.0), PlantKnowledge(), None, 1.0, True, None)
    assert "predicts an RMS error of 29 °C" in poor["warning"]
    assert "warning" not in hp.provenance(plan(0.06), PlantKnowledge(), None, 1.0, True, None)
