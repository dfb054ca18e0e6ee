"""The strain -> temperature reference along the wire's branch (backend/strain_reference.py)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from smalab.backend import strain_reference
from smalab.backend.trajectories import RigLimits, Sampled, TrajectoryError, parse_json, sample
from smalab.sim import constitutive, hysteresis
from smalab.sim.params import WireParams

LOADED = RigLimits(sigma_MPa=200.0)
# falls 0.015 -> 0.006 in 80 s, held 10 s, rises back to 0.015 in 100 s (quasi-static rates)
FALL_HOLD_RISE = {
    "kind": "table",
    "variable": "strain",
    "t_s": [0, 80, 90, 190],
    "values": [0.015, 0.006, 0.006, 0.015],
}


def _walked(s: Sampled, limits: RigLimits) -> np.ndarray:
    assert s.strain is not None
    return strain_reference.walk(
        s.T_C, s.strain, limits.wire, sigma_MPa=limits.sigma_MPa, stiffness_MPa=limits.stiffness_MPa
    )


def test_a_fall_hold_rise_under_200_MPa_is_the_wires_branch() -> None:
    s = sample(parse_json(FALL_HOLD_RISE), LOADED)
    assert s.strain is not None
    # running respond along the reference temperatures gives the asked strain
    np.testing.assert_allclose(_walked(s, LOADED), s.strain, atol=strain_reference.CHECK_TOLERANCE)
    fall, hold, rise = s.t_s < 80, (s.t_s >= 80) & (s.t_s < 90), s.t_s >= 90
    assert np.all(np.diff(s.T_C[fall]) > 0)  # heating branch: a falling strain is a rising T
    assert np.all(np.diff(s.T_C[rise]) < 0)  # detwinning band: a rising strain is a falling T
    # inside Brinson's band at 200 MPa: the floor S(sigma, T) partial, rising as T falls
    floors = [hysteresis.detwinned_floor(200.0, float(T), LOADED.wire) for T in s.T_C[rise]]
    assert 0.0 < floors[0] < floors[-1] < 1.0
    assert np.all(s.T_C[rise] < 49.5) and np.all(s.T_C[rise] > LOADED.wire.M_s_C)
    # the hold cools along passive cooling (at most) from the heating branch down to the band
    T_hold = np.concatenate([[s.T_C[fall][-1]], s.T_C[hold]])
    floor = LOADED.ambient_C + (T_hold[:-1] - LOADED.ambient_C) * np.exp(-LOADED.a2_per_s * 2.0)
    assert np.all(T_hold[1:] >= floor) and T_hold[-1] < T_hold[0] - 5.0


def test_a_reversal_passive_cooling_cannot_follow_is_refused_with_the_time() -> None:
    no_hold = {"kind": "table", "variable": "strain", "t_s": [0, 80, 180], "values": [0.015, 0.006, 0.015]}
    with pytest.raises(
        TrajectoryError, match=r"t = 82 s rises again from 0.006.*passive cooling.*hold the strain"
    ):
        sample(parse_json(no_hold), LOADED)


def test_a_rise_the_load_cannot_detwin_stays_refused_by_one_ways_words() -> None:
    partial = replace(LOADED, sigma_MPa=120.0)  # partial detwinning: 0.0073 at most after 0.006
    with pytest.raises(TrajectoryError, match="120 MPa there, which lets it rise to 0.007314 at most"):
        sample(parse_json(FALL_HOLD_RISE), partial)


def test_no_load_a_falling_strain_is_the_papers_inverse_law() -> None:
    s = sample(
        parse_json({"kind": "table", "variable": "strain", "t_s": [0, 20], "values": [0.015, 0.010]}),
        RigLimits(),
    )
    expected = constitutive.temperature_for_strain(np.linspace(0.015, 0.010, 11)[:-1], 0.0, WireParams())
    np.testing.assert_allclose(s.T_C, expected, atol=1e-9)


@pytest.mark.parametrize(
    "limits",
    [
        replace(LOADED, sigma_MPa=180.0, stiffness_MPa=1000.0),  # a spring: 180 + 1000 (eps_L - eps) MPa
        replace(LOADED, wire=WireParams(law="liang_rogers")),
    ],
    ids=["spring", "liang_rogers"],
)
def test_the_branch_walk_holds_for_a_spring_and_for_eq_6(limits: RigLimits) -> None:
    s = sample(parse_json(FALL_HOLD_RISE), limits)
    assert s.strain is not None
    np.testing.assert_allclose(_walked(s, limits), s.strain, atol=strain_reference.CHECK_TOLERANCE)
    assert np.all(np.diff(s.T_C[s.t_s >= 90]) < 0)


def test_a_hold_at_the_straight_wire_is_the_start_of_the_transformation() -> None:
    T = strain_reference.temperature_reference(
        np.array([0.0, 2.0]),
        np.array([0.0195, 0.0195]),
        WireParams(),
        sigma_MPa=0.0,
        stiffness_MPa=0.0,
        cold_C=22.0,
        a2_per_s=0.047,
    )
    assert T.tolist() == pytest.approx([39.5, 39.5])


def test_a_strain_that_needs_full_austenite_is_refused() -> None:
    with pytest.raises(strain_reference.StrainReferenceError, match="fully austenitic"):
        strain_reference.temperature_reference(
            np.array([0.0]),
            np.array([0.0]),
            WireParams(),
            sigma_MPa=0.0,
            stiffness_MPa=0.0,
            cold_C=22.0,
            a2_per_s=0.047,
        )
    assert math.isinf(float(constitutive.temperature_for_strain(0.0, 0.0, WireParams())))


def test_a_reference_the_wire_would_not_follow_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    # the final walk's check: a wire that showed 1e-5 more at the 4th sample than asked
    real = strain_reference.walk

    def off(*a: object, **kw: float) -> np.ndarray:
        shown = real(*a, **kw)  # type: ignore[arg-type]
        shown[3] += 1e-5
        return shown

    monkeypatch.setattr(strain_reference, "walk", off)
    with pytest.raises(TrajectoryError, match=r"at t = 6 s: the wire brought along the reference shows"):
        sample(parse_json(FALL_HOLD_RISE), LOADED)
