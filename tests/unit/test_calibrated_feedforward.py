"""Tracking with a thermal model recalibrated from the rig's own open-loop data vs the default model.

The rig differs from what the controller assumes (room at 30 °C, or heat loss a2 = 0.06
1/s instead of 0.047). One identification (seed 1) and one tracking seed (0) per case;
benchmarks/calibrated_feedforward.py gives the table over seeds. The figure compared is
the RMS over a fixed window (second half of every step), the same for both runs: the
paper's steady-state figure counts only from each first reach, so a run that creeps up
to (or never reaches) a setpoint is scored on less data. Margins are stated next to each
assertion with the ratio measured over 3 seeds.
"""

from __future__ import annotations

import pytest

from benchmarks.calibrated_feedforward import DEFAULT, Outcome, calibrated, identify, outcome, trajectory
from smalab.backend.control.controllers import ControllerName
from smalab.sim.params import RigParams, ThermalParams

STEPS = trajectory("steps_paper.json")
WARM = RigParams(ambient_C=30.0)
LOSSY = RigParams(thermal=ThermalParams(a2_per_s=0.06))


def side_by_side(rig: RigParams, controller: ControllerName) -> tuple[Outcome, Outcome]:
    fit = identify(rig, seed=1)
    assert fit.ambient_C == pytest.approx(rig.ambient_C, abs=0.05)
    assert fit.a2_per_s == pytest.approx(rig.thermal.a2_per_s, rel=0.01)
    plant = calibrated(fit, rig)
    return (
        outcome(rig, controller, STEPS, False, DEFAULT, seed=0),
        outcome(rig, controller, STEPS, False, plant, seed=0),
    )


def test_calibration_rescues_paper_controller_when_heat_loss_is_higher() -> None:
    # With a2 0.06 the paper's Eq. 13 under-feeds: rule 4 (feed-forward only while e > 2 °C)
    # stalls below every setpoint. The calibrated line reaches them all.
    default, cal = side_by_side(LOSSY, "paper")
    assert default.reached == "0/6" and cal.reached == "6/6"
    assert cal.window_C < 0.2 * default.window_C  # measured 0.08
    assert cal.paper_C < 0.15  # measured 0.087 °C (0.082 mean over 3 seeds)


@pytest.mark.parametrize(("rig", "margin"), [(WARM, 0.95), (LOSSY, 1.08)])
def test_model_controller_with_calibrated_model(rig: RigParams, margin: float) -> None:
    # Warm room: calibration helps (measured ratio 0.90-0.92); higher a2: the model controller's
    # feedback already absorbs the default model's error and calibration does not help
    # (measured window 1.03-1.04, paper figure 1.10-1.11): this only bounds the harm.
    default, cal = side_by_side(rig, "model")
    assert cal.window_C < margin * default.window_C
    assert cal.paper_C < margin * default.paper_C + 0.005


def test_calibration_does_not_hurt_model_controller_on_paper_rig() -> None:
    default, cal = side_by_side(RigParams(), "model")
    assert cal.window_C < 1.03 * default.window_C  # measured 1.00
    assert cal.paper_C < 1.03 * default.paper_C


def test_paper_controller_in_warm_room_settles_better_with_calibrated_line() -> None:
    # The feed-forward line is the chord of the fitted x(dT) over the operating range
    # (smalab.backend.calibration.experiment.feedforward_line): never less than the steady power.
    # A least-squares line over the whole plan under-fed the 35 °C step (ratio 3.8, stalled).
    default, cal = side_by_side(WARM, "paper")
    assert cal.reached == "6/6"
    assert cal.window_C < 0.8 * default.window_C
