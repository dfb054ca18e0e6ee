"""A one-way wire cannot follow a strain that rises again without a bias (issue 11 §1):
`smalab simulate` and the instrument's trajectory check refuse it in words, unless the
rig has a load or a spring that detwins the cooling wire, or every wire is in a joint."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smalab.backend import one_way
from smalab.backend.instrument import Instrument
from smalab.backend.rigfile import load_rig_file, parse_rig_file, resolve
from smalab.backend.settings import Settings
from smalab.backend.trajectories import RigLimits, TrajectoryError, parse_json, sample
from smalab.sim.params import WireParams

RIGS = Path(__file__).parents[2] / "rigs"
WIRE = WireParams()
# Recover to 0.006, hold it 10 s (the wire cools from the heating branch to where a load
# detwins it: backend/strain_reference.py), then straighten again to 0.015 (quasi-static rates).
UP_AGAIN = {
    "kind": "table",
    "variable": "strain",
    "t_s": [0, 30, 40, 80],
    "values": [0.015, 0.006, 0.006, 0.015],
}
DOWN = {"kind": "table", "variable": "strain", "t_s": [0, 20, 60], "values": [0.015, 0.010, 0.006]}


def limits(**kw: float | bool) -> RigLimits:
    return RigLimits(**kw)  # type: ignore[arg-type]


def test_without_a_bias_a_rising_strain_is_refused_in_words() -> None:
    with pytest.raises(TrajectoryError) as err:
        sample(parse_json(UP_AGAIN), limits())
    msg = str(err.value)
    assert msg.startswith("strain 0.00645 at t = 42 s rises again from 0.006")
    assert "a one-way wire keeps its shape as it cools" in msg
    assert "the rig's load is 0 MPa there" in msg and "[[joint]]" in msg and "--load/--spring" in msg
    # Falling strain (heating) is what a one-way wire does: unchanged.
    assert sample(parse_json(DOWN), limits()).strain is not None


def test_a_load_above_the_detwinning_stress_lets_the_wire_straighten_again() -> None:
    # sigma_f^cr = 170 MPa: 200 MPa detwins all of it on cooling (docs/joints.md).
    assert sample(parse_json(UP_AGAIN), limits(sigma_MPa=200.0)).strain is not None
    # Below sigma_s^cr = 100 MPa nothing detwins: refused.
    with pytest.raises(TrajectoryError, match="the rig's load is 90 MPa there"):
        sample(parse_json(UP_AGAIN), limits(sigma_MPa=90.0))


def test_a_partial_detwinning_load_reaches_only_part_of_the_way() -> None:
    # 120 MPa: u = 20/70, S = (1 - cos(pi u))/2, eps <= eps_L S + sigma/E_M
    s = 0.5 * (1.0 - np.cos(np.pi * 20.0 / 70.0))
    top = WIRE.eps_L * s + 120.0 / WIRE.E_M_MPa
    assert one_way.highest_after_cooling(0.001, 120.0, WIRE, 22.0) == pytest.approx(top)
    t = np.array([0.0, 20.0, 40.0])
    assert (
        one_way.first_unfollowable(
            t, np.array([0.01, 0.001, top - 1e-5]), WIRE, sigma_MPa=120.0, stiffness_MPa=0.0, cold_C=22.0
        )
        is None
    )
    found = one_way.first_unfollowable(
        t, np.array([0.01, 0.001, top + 1e-4]), WIRE, sigma_MPa=120.0, stiffness_MPa=0.0, cold_C=22.0
    )
    assert found is not None and found[0] == 2 and found[3] == pytest.approx(top)


def test_a_spring_is_a_bias_where_its_stress_detwins() -> None:
    # sigma = 60 + 8000 (eps_L - eps) falls as the wire straightens: it detwins part of the way.
    # At 0.01095 (t = 62 s) it is 60 + 8000 * (0.0195 - 0.01095) = 128.4 MPa, which reaches 0.00954.
    with pytest.raises(TrajectoryError, match=r"strain 0.01095 at t = 62 s .* load is 128.4 MPa there"):
        sample(parse_json(UP_AGAIN), limits(sigma_MPa=60.0, stiffness_MPa=8000.0))
    s = 0.5 * (1.0 - np.cos(np.pi * 28.4 / 70.0))
    assert one_way.highest_after_cooling(0.006, 128.4, WIRE, 22.0) == pytest.approx(
        WIRE.eps_L * s + 128.4 / WIRE.E_M_MPa
    )
    # a stiffer spring: 60 + 30000 * 0.0045 = 195 MPa, above sigma_f^cr.
    assert sample(parse_json(UP_AGAIN), limits(sigma_MPa=60.0, stiffness_MPa=30000.0)).strain is not None


def test_the_elastic_give_of_a_softening_wire_is_allowed() -> None:
    # Under 50 MPa the cooling wire softens (E_A -> E_M): its strain rises by at most 50 (1/E_M - 1/E_A).
    give = 50.0 * (1 / WIRE.E_M_MPa - 1 / WIRE.E_A_MPa)
    t = np.array([0.0, 20.0, 40.0])
    kw = {"sigma_MPa": 50.0, "stiffness_MPa": 0.0, "cold_C": 22.0}
    assert one_way.first_unfollowable(t, np.array([0.01, 0.005, 0.005 + 0.9 * give]), WIRE, **kw) is None
    assert one_way.first_unfollowable(t, np.array([0.01, 0.005, 0.005 + 1.1 * give]), WIRE, **kw) is not None


def test_the_rigs_load_reaches_the_check(tmp_path: Path) -> None:
    text = (RIGS / "sim.toml").read_text() + '\n[sim.load]\nkind = "constant"\nsigma_MPa = 200.0\n'
    spec = resolve(parse_rig_file(text, "loaded.toml"))
    lim = RigLimits.for_rig(spec.rig, spec.model_wire, 90.0, 200.0)
    assert lim.sigma_MPa == 200.0
    assert sample(parse_json(UP_AGAIN), lim).strain is not None
    plain = load_rig_file(RIGS / "sim.toml")  # today's sim rig: no load (sigma 0 MPa)
    assert plain.rig.load.sigma_MPa == 0.0
    with pytest.raises(TrajectoryError, match="rises again"):
        sample(parse_json(UP_AGAIN), RigLimits.for_rig(plain.rig, plain.model_wire, 90.0, 200.0))


@pytest.mark.parametrize(("rig", "refused"), [("sim.toml", True), ("sim-cannula.toml", False)])
def test_the_instruments_trajectory_check_knows_the_joints(tmp_path: Path, rig: str, refused: bool) -> None:
    inst = Instrument(Settings(rig=str(RIGS / rig), storage_dir=tmp_path / "data"))
    try:
        if refused:
            with pytest.raises(TrajectoryError, match="a one-way wire keeps its shape"):
                inst.check_trajectory(UP_AGAIN)
        else:  # every wire has its antagonist in a [[joint]]
            assert inst.check_trajectory(UP_AGAIN)[1].strain is not None
    finally:
        inst.close()


def smalab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "smalab.backend.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_simulate_refuses_a_rising_strain_unless_given_a_load(tmp_path: Path) -> None:
    path = tmp_path / "up_again.json"
    path.write_text(json.dumps(UP_AGAIN))
    p = smalab("simulate", str(path), "--json")
    assert p.returncode == 2
    assert p.stderr.startswith("smalab: error: strain 0.00645 at t = 42 s rises again from 0.006")
    assert p.stdout == ""
    p = smalab("simulate", str(path), "--json", "--load", "200")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["kind"] == "table"
    p = smalab("simulate", str(path), "--spring", "-1")
    assert p.returncode == 2 and "--spring must be >= 0" in p.stderr
