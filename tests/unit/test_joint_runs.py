"""A joint run's pure parts: the plan's checks, the stored programs and the loop's references
(backend/instrument/joint_runs.py), a planned wire's controller per segment
(backend/control/segmented.py), and the figures read back (backend/instrument/joint_tables.py)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.control.controllers import PlantKnowledge
from smalab.backend.control.program import PLANNED, ProgramOptions, RunProgram
from smalab.backend.control.segmented import SegmentedController, segments
from smalab.backend.errors import Invalid
from smalab.backend.instrument import joint_runs as jr
from smalab.backend.instrument.joint_tables import switches_used
from smalab.backend.rigfile import load_rig_file
from smalab.backend.rigfile_joints import CannulaRig, cannula_of
from smalab.backend.trajectories import Sampled

RIGS = Path(__file__).resolve().parents[2] / "rigs"
RAMP = {"kind": "table", "variable": "angle_deg", "joint": 0, "t_s": [0, 20, 30], "values": [0, 10, 10]}


@pytest.fixture(scope="module")
def cannula() -> CannulaRig:
    c = cannula_of(load_rig_file(RIGS / "sim-cannula.toml").file)
    assert c is not None
    return c


def test_a_planned_ramp_becomes_one_wires_program_and_back(cannula: CannulaRig) -> None:
    plans = jr.plan(jr.JointRequest(RAMP), cannula)
    jr.check_exclusive(plans, cannula)
    stored = jr.stored_programs(plans, cannula, 4, "model")
    assert [p["kind"] for p in stored] == [PLANNED, PLANNED, "off", "off"]
    assert [p.get("joint") for p in stored] == [0, 0, None, None]
    refs = jr.references(stored)
    assert refs[2] is None and refs[3] is None
    a, b = refs[0], refs[1]
    assert a is not None and b is not None
    np.testing.assert_array_equal(np.isfinite(a.T_C), np.isfinite(plans[0].T_ref_C[:, 0]))
    assert not np.isfinite(b.T_C).any()  # a monotone ramp: wire b never heats
    assert np.nanmax(a.T_C) == pytest.approx(float(np.nanmax(plans[0].T_ref_C[:, 0])), abs=1e-3)


def test_a_plan_heating_both_wires_of_a_pair_is_refused(cannula: CannulaRig) -> None:
    plan = jr.plan(jr.JointRequest(RAMP), cannula)[0]
    T = plan.T_ref_C.copy()
    T[50, 1] = 40.0  # wire b on in a period where wire a is heated
    assert np.isfinite(T[50, 0])
    with pytest.raises(Invalid, match=r"at t = 10\.0 s the program heats both wires of joint proximal"):
        jr.check_exclusive([replace(plan, T_ref_C=T)], cannula)


def test_refusals_in_words(cannula: CannulaRig) -> None:
    with pytest.raises(Invalid, match="this rig has no joints"):
        jr.plan(jr.JointRequest(RAMP), None)
    with pytest.raises(Invalid, match=r"joint 2: this rig has joints 0 to 1 \(proximal, distal\)"):
        jr.plan(jr.JointRequest({**RAMP, "joint": 2}), cannula)
    with pytest.raises(Invalid, match="early_C"):
        jr.plan(jr.JointRequest(RAMP, rule="early"), cannula)
    far = {**RAMP, "values": [0, 60, 60]}
    with pytest.raises(jr.PlanRefusal, match="outside its reach") as exc:
        jr.plan(jr.JointRequest(far), cannula)
    assert exc.value.nearest is not None and exc.value.extra["t_s"] == exc.value.t_s
    with pytest.raises(Invalid, match="antagonistic pair"):
        jr.check_pairs([0, 1], cannula)
    jr.check_pairs([0, 3], cannula)  # one wire of each pair
    jr.check_pairs([0, 1], None)  # a rig without joints: any wires


def test_the_early_switch_sets_the_loops_thresholds(cannula: CannulaRig) -> None:
    req = jr.JointRequest(RAMP, rule="early", early_C=36.0)
    assert [p.thresholds_C for p in jr.pairs(cannula, req.switch_rule())] == [(36.0, 36.0)] * 2
    assert [p.thresholds_C for p in jr.pairs(cannula, jr.JointRequest(RAMP).switch_rule())] == [
        (28.0, 28.0)
    ] * 2
    job = jr.job(req, jr.plan(req, cannula), cannula)["joint_run"]
    assert job["thresholds_C"] == [[36.0, 36.0]] * 2 and job["pairs"] == [[0, 1], [2, 3]]


def _ref(T: list[float]) -> Sampled:
    t = np.arange(len(T)) * 0.2
    return Sampled(kind=PLANNED, name=None, duration_s=len(T) * 0.2, t_s=t, T_C=np.array(T, dtype=np.float64))


def test_a_planned_wire_is_off_between_its_segments_with_a_fresh_controller_each() -> None:
    nan = math.nan
    ref = _ref([40.0] * 5 + [nan] * 5 + [45.0] * 5)
    assert segments(ref.T_C) == [(0, 5), (10, 15)]
    plant = PlantKnowledge()
    c = SegmentedController("paper", ref, plant)
    widths = [c.decide(0.2 * k, 22.0) for k in range(15)]
    assert all(w > 0 for w in widths[:5]) and widths[5:10] == [0.0] * 5 and all(w > 0 for w in widths[10:])
    first = c._current
    c2 = SegmentedController("paper", ref, plant)
    for k in range(11):
        c2.decide(0.2 * k, 22.0)
    assert c2._current is not None and c2._current is not first
    # in a run: the program's widths for a planned wire, and NaN as its reference where off
    prog = RunProgram([ref], replace(plant, period_ms=200.0), ProgramOptions(controller="model"))
    out = [prog.next_period([22.0]) for _ in range(15)]
    assert [w[0] == 0.0 for w in out if w is not None][5:10] == [True] * 5
    assert math.isnan(ref.reference_scalar(1.2)) and ref.reference_scalar(0.4) == 40.0


def test_switches_used_counts_hand_overs_between_the_pairs_wires() -> None:
    per = 4
    periods = [(1, 0), (1, 0), (0, 0), (0, 1), (0, 0), (0, 1), (1, 0)]  # a, a, -, b, -, b, a
    switch = np.zeros((len(periods) * per, 4), dtype=bool)
    for k, (a, b) in enumerate(periods):
        switch[k * per, 0], switch[k * per, 1] = a, b
    assert switches_used(switch, (0, 1), per) == 2
    assert switches_used(switch, (2, 3), per) == 0
