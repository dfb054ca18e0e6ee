"""The batch simulator (backend.batch) against today's headless runs (backend.headless)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from smalab.backend import headless
from smalab.backend.batch import run_batch
from smalab.backend.batch_members import Member, MemberResult
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import WireGains
from smalab.backend.headless import RunSetup
from smalab.backend.rigfile import load_rig_file
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import Sampled, parse_json, sample
from smalab.sim.params import LoadParams
from smalab.sim.rig import encoder_counts

ROOT = Path(__file__).resolve().parents[2]
COLUMNS = (
    "t_s",
    "t_traj_s",
    "T_ref_C",
    "T_meas_C",
    "T_true_C",
    "width_ms",
    "strain_model",
    "strain_measured",
)


def _ref(name: str, setup: RunSetup, **changes: object) -> Sampled:
    data = json.loads((ROOT / "examples" / name).read_text())
    data.update(changes)
    return sample(parse_json(data), setup.limits())


def _assert_tables_equal(a: RunTable, b: RunTable) -> None:
    assert a.T_meas_C.shape == b.T_meas_C.shape
    for col in COLUMNS:
        np.testing.assert_allclose(getattr(a, col), getattr(b, col), rtol=0, atol=1e-9, err_msg=col)
    np.testing.assert_array_equal(a.switch, b.switch)
    np.testing.assert_array_equal(a.encoder_counts, b.encoder_counts)


def _assert_metrics_equal(h: headless.RunResult, r: MemberResult) -> None:
    assert r.error is None
    assert len(h.metrics) == len(r.metrics)
    for mh, mr in zip(h.metrics, r.metrics, strict=True):
        dh, dr = mh.to_dict(), mr.to_dict()
        assert dh.keys() == dr.keys()
        for key, vh in dh.items():
            vr = dr[key]
            if isinstance(vh, float) and isinstance(vr, float):
                assert vr == pytest.approx(vh, rel=1e-9, abs=1e-12), key
            else:
                assert vr == vh, key


def _warm_room() -> RunSetup:
    spec = load_rig_file(ROOT / "rigs" / "sim-warm-room.toml")
    return RunSetup(
        rig=spec.rig, model_wire=spec.model_wire, plant=spec.plant, period_ms=spec.plant.period_ms
    )


CASES = [
    ("paper", "steps_paper.json", False, None),
    ("model", "steps_paper.json", True, None),
    ("paper", "poly7_heating.json", True, None),
    ("model", "poly6_heating.json", True, None),
    ("paper", "poly7_heating.json", True, "warm"),
    ("model", "steps_paper.json", True, "warm"),
]


@pytest.mark.parametrize(("controller", "name", "preheat", "rig"), CASES)
def test_a_batch_of_one_is_the_headless_run(
    controller: str, name: str, preheat: bool, rig: str | None
) -> None:
    base = _warm_room() if rig == "warm" else RunSetup()
    setup = replace(base, controller=controller, preheat=preheat, seed=7)  # type: ignore[arg-type]
    ref = _ref(name, setup)
    h = headless.run([ref], setup)
    [with_table] = run_batch([Member((ref,), setup)], tables=True)
    [without] = run_batch([Member((ref,), setup)])
    assert with_table.table is not None and without.table is None
    _assert_tables_equal(h.table, with_table.table)
    # The figures accumulated row by row (no table) equal the table's.
    _assert_metrics_equal(h, with_table)
    _assert_metrics_equal(h, without)
    assert without.ticks == len(h.table.t_s)
    rig = setup.rig
    on_ticks = int(np.count_nonzero(h.table.switch[:, 0]))
    assert without.energy_J[0] == pytest.approx(on_ticks * rig.current_A**2 * rig.thermal.R_ohm * rig.tick_s)


def test_several_wires_with_their_own_controllers_gains_and_a_held_off_one() -> None:
    setup = RunSetup(rig=replace(RunSetup().rig, n_wires=3), preheat=True, seed=2)
    refs = (_ref("poly7_heating.json", setup), None, _ref("steps_paper.json", setup))
    controllers: tuple[ControllerName, ...] = ("model", "paper", "paper")
    gains = (None, None, WireGains(paper=PaperGains(kp=30.0)))
    h = headless.run(refs, setup, controllers, wire_gains=gains)
    member = Member(refs, setup, controllers, wire_gains=gains)
    [r] = run_batch([member], tables=True)
    assert r.table is not None
    _assert_tables_equal(h.table, r.table)
    _assert_metrics_equal(h, r)
    [r_no_table] = run_batch([member])
    _assert_metrics_equal(h, r_no_table)
    assert r.metrics[1].kind == "off"


def test_a_batch_of_several_gives_each_member_its_own_run() -> None:
    base = RunSetup(preheat=True)
    warm = _warm_room()
    hot_room = replace(base.rig, ambient_C=26.0, thermal=replace(base.rig.thermal, a2_per_s=0.052))
    members = [
        Member((_ref("poly7_heating.json", base),), replace(base, seed=1)),
        Member((_ref("poly7_heating.json", base),), replace(base, seed=2, controller="model")),
        Member(
            (_ref("poly7_heating.json", base),),
            replace(base, seed=3),
            paper_gains=PaperGains(kp=80.0, kd=30_000.0),
        ),
        Member(
            (_ref("poly7_heating.json", base),),
            replace(base, seed=4, controller="model", period_ms=100.0),
            model_gains=ModelGains(lead_s=0.5, observer_gain=0.6),
        ),
        Member((_ref("poly7_heating.json", base),), replace(base, seed=5, rig=hot_room)),
        Member(  # the kick past a sample's step, at the shortest period a rig file allows
            (_ref("poly6_heating.json", base),),
            replace(base, seed=8, controller="model", period_ms=20.0),
            model_gains=ModelGains(kick_gain=0.3, kick_window_s=0.35, kick_max_step_C=1.0),
        ),
        Member((_ref("steps_paper.json", warm),), replace(warm, seed=6, controller="model", preheat=True)),
    ]
    batch = run_batch(members)
    tabled = run_batch(members, tables=True, threads=2, chunk_periods=7)
    for m, r, rt in zip(members, batch, tabled, strict=True):
        h = _headless(m)
        _assert_metrics_equal(h, r)
        assert rt.table is not None
        _assert_tables_equal(h.table, rt.table)


def _headless(m: Member) -> headless.RunResult:
    return headless.run(
        list(m.refs),
        m.setup,
        m.controllers,
        paper_gains=m.paper_gains,
        model_gains=m.model_gains,
        wire_gains=m.wire_gains,
    )


def test_a_preheat_that_times_out_is_reported_not_raised() -> None:
    setup = RunSetup(preheat=True, preheat_max_s=5.0)
    ref = _ref("poly7_heating.json", setup)
    with pytest.raises(ValueError, match="preheat did not reach"):
        headless.run([ref], setup)
    [r] = run_batch([Member((ref,), setup)])
    assert r.metrics == () and r.error is not None and "preheat did not reach" in r.error


def test_bad_members_are_refused_with_a_message() -> None:
    setup = RunSetup()
    ref = _ref("steps_paper.json", setup)
    with pytest.raises(ValueError, match="2 trajectories for 1 wires"):
        run_batch([Member((ref, ref), setup)])
    with pytest.raises(ValueError, match="every wire is held off"):
        run_batch([Member((None,), setup)])
    open_loop = sample(parse_json({"kind": "open_loop", "width_ms": 50, "duration_s": 10}), setup.limits())
    with pytest.raises(ValueError, match="closed-loop"):
        run_batch([Member((open_loop,), setup)])
    assert run_batch([]) == []


def test_the_strain_figure_on_a_spring_loaded_liang_rogers_wire() -> None:
    # The strain figure's Eqs. 1-7 are evaluated once per conversion, only for counted rows,
    # and reused while their inputs hold: on a spring (the equilibrium iterated) under a
    # stress, with Eq. 6 for both the true and the modelled wire, it still equals the table's.
    base = RunSetup()
    wire = replace(base.rig.true_wire, law="liang_rogers")
    rig = replace(
        base.rig, true_wire=wire, load=LoadParams(kind="spring", sigma_MPa=60.0, stiffness_MPa=800.0)
    )
    for controller in ("paper", "model"):
        setup = replace(base, rig=rig, model_wire=wire, controller=controller, preheat=True, seed=11)
        ref = _ref("poly7_heating.json", setup)
        h = headless.run([ref], setup)
        [r] = run_batch([Member((ref,), setup)])
        _assert_metrics_equal(h, r)
        assert h.metrics[0].rms_strain_error > 0.0


def test_many_members_of_different_lengths_on_threads_equal_their_single_runs() -> None:
    # More members than threads, in groups the threads take as they finish one; the members'
    # lengths differ (a preheat, a shorter trajectory), so the groups end at different times.
    base = RunSetup()
    short = _ref("poly6_heating.json", base)
    steps = _ref("steps_paper.json", base)
    members = [
        Member((short if i % 3 else steps,), replace(base, seed=i, preheat=i % 2 == 0)) for i in range(12)
    ]
    singles = [run_batch([m])[0] for m in members]
    for threads in (2, 3):
        for r, s in zip(run_batch(members, threads=threads, chunk_periods=37), singles, strict=True):
            assert r.metrics == s.metrics and r.energy_J == s.energy_J and r.ticks == s.ticks
    assert len({s.ticks for s in singles}) > 1


@pytest.mark.parametrize(
    "load",
    [LoadParams(sigma_MPa=140.0), LoadParams(kind="spring", sigma_MPa=90.0, stiffness_MPa=800.0)],
    ids=["constant-140MPa", "spring"],
)
def test_a_heat_cool_cycle_under_load_is_the_headless_run(load: LoadParams) -> None:
    # The true wire's hysteresis (sim.hysteresis_jit) exercised: heated through its
    # transformation, then cooled below M_f under a load that detwins it, so that the
    # encoder's strain on cooling is far from the heating curve at the same temperature.
    base = RunSetup()
    rig = replace(base.rig, load=load)
    down = np.arange(0.0, 121.0, 10.0)
    cycle = {  # up to 75 °C, then down a little slower than passive cooling (a2 0.047/s)
        "kind": "table",
        "t_s": [0.0, 60.0, *(80.0 + down).tolist()],
        "values": [30.0, 75.0, *(23.5 + 51.5 * np.exp(-0.04 * down)).tolist()],
    }
    for controller in ("paper", "model"):
        setup = replace(base, rig=rig, controller=controller, preheat=True, seed=5)  # type: ignore[arg-type]
        ref = sample(parse_json(cycle), setup.limits())
        h = headless.run([ref], setup)
        [r] = run_batch([Member((ref,), setup)], tables=True)
        [no_table] = run_batch([Member((ref,), setup)])
        assert r.table is not None
        _assert_tables_equal(h.table, r.table)
        _assert_metrics_equal(h, r)
        _assert_metrics_equal(h, no_table)
        heating_curve = encoder_counts(h.table.T_true_C, rig)[:, 0]
        after_hot = np.arange(len(h.table.t_s)) > np.argmax(h.table.T_true_C[:, 0])
        cold = (h.table.T_true_C[:, 0] < rig.true_wire.M_f_C + 1.0) & after_hot
        assert cold.sum() > 1000  # the run did cool below M_f
        eps = h.table.strain_measured[:, 0]
        # Cooled under the load the wire straightens part-way again (detwinned, not the whole
        # way back up its heating curve to the straightened start's strain).
        assert eps[-1] > np.min(eps) + 5e-4
        assert np.min(np.abs(h.table.encoder_counts[cold, 0] - heating_curve[cold])) > 10
