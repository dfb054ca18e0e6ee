"""Joints in the loop: the sim driver's joints (hardware/sim_driver.py) and the loop's switch-rule
enforcement (backend/loop/joint_guard.py)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions
from smalab.backend.control.schedule import lay_windows
from smalab.backend.loop import messages as m
from smalab.backend.loop.config import LoopConfig, make_driver
from smalab.backend.loop.joint_guard import PairGuard, guard, initial
from smalab.backend.loop.ring import TelemetryRing
from smalab.backend.loop.tick import Loop
from smalab.backend.rigfile import load_rig_file
from smalab.backend.trajectories import RigLimits, Sampled, parse_json, sample
from smalab.hardware.sim_driver import SimDriver
from smalab.sim.joint_model import JointParams
from smalab.sim.joint_plant import JointRig, JointSim
from smalab.sim.params import RigParams, SimJoint
from smalab.sim.rig import SimRig, conversion_ticks

RIGS = Path(__file__).resolve().parents[2] / "rigs"
PER = 100  # ticks in the 200 ms period at 500 Hz


def cannula() -> RigParams:
    return load_rig_file(RIGS / "sim-cannula.toml").rig


def drive(d: SimDriver, widths_ms: list[float], periods: int) -> None:
    pattern = lay_windows(widths_ms, PER, 2.0)
    for _ in range(periods):
        for k in range(PER):
            d.write([bool(v) for v in pattern[k]])


def test_the_cannula_rig_file_gives_the_driver_its_joints() -> None:
    rig = cannula()
    assert [j.wires for j in rig.joints] == [(0, 1), (2, 3)]
    assert rig.joints[0].counts_per_deg == pytest.approx(4096 / 360, rel=1e-6)


def test_heating_one_wire_of_each_pair_bends_each_joint_toward_it() -> None:
    d = SimDriver(cannula())
    d.open()
    assert d.read().joint_counts == (0, 0)
    drive(d, [120.0, 0.0, 0.0, 120.0], periods=150)  # 30 s: wire a of joint 0, wire b of joint 1
    r = d.read()
    assert r.joint_counts is not None and len(r.joint_counts) == 2
    assert r.joint_counts[0] > 100 and r.joint_counts[1] < -100  # counts: about 11.4 per degree
    for counts, state, j in zip(r.joint_counts, d.joints, d.params.joints, strict=True):
        assert counts == round(state.angle_deg * j.counts_per_deg)
    assert r.joint_counts[0] == -r.joint_counts[1]  # the same wire, the same heating: mirror images


def test_the_drivers_joint_follows_the_headless_joint_plant() -> None:
    """The driver's joint is sim/joint_plant.py's: the same wires, thermal model and balance."""
    rig = cannula()
    jr = JointRig(JointParams(rig.true_wire, rig.true_wire, 0.5), replace(rig, n_wires=2, joints=()))
    sim = JointSim(jr)
    d = SimDriver(replace(rig, n_wires=2, joints=(SimJoint((0, 1), 0.5, 4096 / 360),)))
    d.open()
    for widths, periods in (([150.0, 0.0], 100), ([0.0, 0.0], 150), ([0.0, 140.0], 100)):
        for _ in range(periods):
            pattern = lay_windows(widths, PER, 2.0)
            block = sim.step(pattern)
            for k in range(PER):
                d.write([bool(v) for v in pattern[k]])
            assert d.joints[0].angle_deg == pytest.approx(math.degrees(block.angle_true_rad), abs=0.05)
    assert math.degrees(block.angle_true_rad) < -20.0  # it went over to wire b's side


def test_a_rig_without_joints_reads_as_before() -> None:
    """No joints: the driver's readings are sim.rig's, reading for reading (no joint counts)."""
    rig = replace(cannula(), joints=())
    d = SimDriver(rig, seed=3)
    d.open()
    plain = SimRig(rig, seed=3)
    pattern = lay_windows([100.0, 0.0, 40.0, 0.0], PER, 2.0)
    conv = conversion_ticks(rig)
    for _ in range(20):
        for start in range(0, PER, conv):
            for k in range(start, start + conv):
                d.write([bool(v) for v in pattern[k]])
            block = plain.step(pattern[start : start + conv])
            r = d.read()
            assert r.T_C == tuple(float(v) for v in block.T_meas_C[-1])
            assert r.encoder_counts == tuple(int(v) for v in block.encoder_counts[-1])
            assert r.joint_counts is None
    assert r.T_C[0] > 27.0 > r.T_C[2] > 23.0  # heated, and heated less


def test_a_joint_on_a_wire_the_rig_lacks_is_refused() -> None:
    with pytest.raises(ValueError, match="distinct wire"):
        RigParams(n_wires=2, joints=(SimJoint((1, 2)),))
    with pytest.raises(ValueError, match="distinct"):
        SimJoint((1, 1))


# -- the guard -------------------------------------------------------------------------------
PAIRS = (PairGuard((0, 1), (28.0, 28.0)), PairGuard((2, 3), (36.0, 36.0)))


def test_the_guard_never_heats_both_wires_of_a_pair() -> None:
    states = initial(PAIRS)
    g = guard(PAIRS, states, [50.0, 60.0, 10.0, 20.0], [22.0] * 4)
    assert g.widths_ms == [50.0, 0.0, 10.0, 0.0]  # the first asked of each pair
    assert g.both_asked == (True, True)
    # once wire 1 is the active one, a program asking for both heats wire 1 alone
    g = guard(PAIRS[:1], (replace(states[0], active=1),), [50.0, 60.0], [22.0, 22.0])
    assert g.widths_ms == [0.0, 60.0]


def test_the_antagonist_waits_until_the_active_wire_reads_below_its_threshold() -> None:
    pair = PAIRS[:1]
    states = guard(pair, initial(pair), [80.0, 0.0], [22.0, 22.0]).states
    assert states[0].active == 0
    for T_hot in (55.0, 40.0, 28.5, 28.0):  # at the threshold is not below it
        g = guard(pair, states, [0.0, 70.0], [T_hot, 22.0])
        assert g.widths_ms == [0.0, 0.0] and g.waiting == (True,)
        states = g.states
    g = guard(pair, states, [0.0, 70.0], [27.9, 22.0])
    assert g.widths_ms == [0.0, 70.0] and g.waiting == (False,) and g.states[0].active == 1


def test_the_early_switch_hands_over_at_its_own_threshold() -> None:
    pair = PAIRS[1:]  # threshold 36 °C
    states = guard(pair, initial(pair), [0.0, 0.0, 0.0, 80.0], [22.0] * 4).states
    assert guard(pair, states, [0.0, 0.0, 60.0, 0.0], [22.0, 22.0, 22.0, 36.5]).widths_ms[2] == 0.0
    assert guard(pair, states, [0.0, 0.0, 60.0, 0.0], [22.0, 22.0, 22.0, 35.9]).widths_ms[2] == 60.0


def test_a_period_asking_nothing_keeps_the_active_wire() -> None:
    pair = PAIRS[:1]
    states = guard(pair, initial(pair), [80.0, 0.0], [22.0, 22.0]).states
    g = guard(pair, states, [0.0, 0.0], [60.0, 22.0])
    assert g.states == states and g.widths_ms == [0.0, 0.0]


def test_random_programs_never_heat_a_pair_together_nor_hand_over_hot() -> None:
    rng = np.random.default_rng(0)
    states = initial(PAIRS)
    for _ in range(2000):
        widths = list(np.where(rng.random(4) < 0.5, rng.uniform(1, 150, 4), 0.0))
        T = list(rng.uniform(22.0, 60.0, 4))
        g = guard(PAIRS, states, widths, T)
        for p, before, after in zip(PAIRS, states, g.states, strict=True):
            a, b = p.wires
            assert not (g.widths_ms[a] > 0 and g.widths_ms[b] > 0)
            if before.active is not None and after.active != before.active:
                hot = p.wires[before.active]
                assert T[hot] < p.thresholds_C[before.active]
        states = g.states


# -- the loop ------------------------------------------------------------------------------
class _Events:
    def __init__(self) -> None:
        self.items: list[object] = []

    def put(self, event: object) -> None:
        self.items.append(event)


def _steps(T_C: list[float], hold_s: float) -> Sampled:
    return sample(
        parse_json({"kind": "steps", "steps": [{"T_C": T, "hold_s": hold_s} for T in T_C]}), RigLimits()
    )


def test_the_loop_never_heats_both_wires_of_a_pair_and_waits_for_the_cooling() -> None:
    """A program that asks for both wires of joint 0 at once (wire 0 hot first, then wire 1):
    the loop heats wire 0 alone, and wire 1 only once wire 0 reads below its M_f (28 °C)."""
    rig = cannula()
    cfg = LoopConfig(rig=rig)
    ring = TelemetryRing.create(rig.n_wires, 1 << 16, len(rig.joints))
    loop = Loop(cfg, make_driver(cfg), ring, _Events())
    loop.driver.open()
    try:
        refs = (_steps([50.0, 22.0, 22.0], 20.0), _steps([40.0], 60.0), None, None)
        loop.handle(m.StartRun(1, refs, ProgramOptions(), PaperGains(), ModelGains(), seed=0))
        while loop.program is not None:  # 60 s: 30000 ticks, within the ring
            loop.step([], 0.0, 0.0)
        table = ring.read_since(0)[0]
        table = table[table["run_id"] == 1]
        sw, T = table["switch"].astype(bool), table["T_meas_C"]
        assert not (sw[:, 0] & sw[:, 1]).any()
        assert sw[:, 0].any() and sw[:, 1].any() and not sw[:, 2:].any()
        first_b = int(np.flatnonzero(sw[:, 1])[0])
        assert first_b > int(np.flatnonzero(sw[:, 0])[-1])
        assert T[first_b, 0] < 28.0 and T[:first_b, 0].max() > 40.0
        counts = table["joint_counts"]
        assert counts.shape[1] == 2 and counts[:, 0].max() > 10  # bent toward wire 0 (11.4 counts/deg)
        assert not counts[:, 1].any()  # joint 1's wires were never heated
    finally:
        ring.close()


def test_a_run_that_starts_with_a_wire_left_hot_waits_for_it_to_cool() -> None:
    """The guard at a run's start (the loop's last readings): a wire above its threshold is the
    active one, so its antagonist is held off until it reads below, as at a switch mid-run."""
    pair = PAIRS[:1]
    states = initial(pair, [55.0, 22.0])
    assert states[0].active == 0
    g = guard(pair, states, [0.0, 70.0], [55.0, 22.0])
    assert g.widths_ms == [0.0, 0.0] and g.waiting == (True,)
    g = guard(pair, g.states, [0.0, 70.0], [27.9, 22.0])
    assert g.widths_ms == [0.0, 70.0] and g.states[0].active == 1
    assert initial(pair, [22.0, 40.0])[0].active == 1
    assert initial(pair, [40.0, 50.0])[0].active == 1  # both hot: the hotter
    assert initial(pair, [22.0, 22.0])[0].active is None  # none hot: whichever is asked first
    assert initial(pair, [float("nan"), 22.0])[0].active is None
    assert initial(pair)[0].active is None  # no reading yet
