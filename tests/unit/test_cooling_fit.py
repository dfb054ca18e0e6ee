"""M_s, M_f and C_M fitted from a cooling branch under load (issue 11 §1), on strain made by
the hysteretic wire itself (sim/hysteresis.py) with RTD noise and encoder quantisation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from smalab.backend.calibration.cooling_fit import cooling_record, fit_cooling_run, model_strain
from smalab.sim import constitutive
from smalab.sim.params import LoadParams, WireParams

PRIOR = WireParams()  # M_s 37, M_f 28 °C, C_M 8 MPa/°C
TRUE = replace(PRIOR, M_s_C=35.0, M_f_C=24.0, C_M_MPa_per_C=9.0)
DT = 0.02  # s, the RTD's 50 Hz
QUANTUM = 3.2e-5  # strain per encoder count, about twice the default encoder's


def run(sigma: float, seed: int = 0, cool: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heat 22 -> 80 °C at 0.5 °C/s, hold 10 s, then cool passively (a2 0.047/s) for 90 s."""
    T = np.concatenate(
        [22 + 0.5 * np.arange(0, 116, DT), np.full(500, 80.0)]
        + ([22 + 58 * np.exp(-0.047 * np.arange(0, 90, DT))] if cool else [])
    )
    rng = np.random.default_rng(seed)
    eps = model_strain(T, np.full(T.shape, sigma), TRUE)
    eps_m = np.round((eps + rng.normal(0, 5e-6, eps.shape)) / QUANTUM) * QUANTUM
    T_m = np.round((T + rng.normal(0, 0.02, T.shape)) / 0.01) * 0.01
    return np.arange(T.size) * DT, T_m, eps_m


@pytest.mark.parametrize("sigma", [120.0, 140.0])
def test_a_load_in_the_detwinning_band_shows_all_three(sigma: float) -> None:
    t, T, eps = run(sigma)
    fit = fit_cooling_run(t, T, eps, LoadParams(sigma_MPa=sigma), 0.0, PRIOR)
    assert fit is not None and fit.converged
    p = fit.params
    assert all(p[k].fitted for k in ("M_s_C", "M_f_C", "C_M_MPa_per_C"))
    assert p["M_s_C"].value == pytest.approx(35.0, abs=0.1)
    assert p["M_f_C"].value == pytest.approx(24.0, abs=0.3)
    assert p["C_M_MPa_per_C"].value == pytest.approx(9.0, abs=0.2)
    assert fit.wire.M_s_C == p["M_s_C"].value and fit.wire.A_s_C == PRIOR.A_s_C
    assert fit.residual_rms < 2 * QUANTUM


def test_below_the_detwinning_stress_c_m_is_not_identifiable() -> None:
    # 50 MPa detwins nothing: the strain creeps only as the wire softens (M_s, M_f), not C_M.
    t, T, eps = run(50.0)
    fit = fit_cooling_run(t, T, eps, LoadParams(sigma_MPa=50.0), 0.0, PRIOR)
    assert fit is not None
    assert not fit.params["C_M_MPa_per_C"].fitted and fit.params["C_M_MPa_per_C"].value == PRIOR.C_M_MPa_per_C
    assert "not identifiable" in fit.params["C_M_MPa_per_C"].note
    assert fit.params["M_s_C"].value == pytest.approx(35.0, abs=0.6)
    assert fit.params["M_f_C"].value == pytest.approx(24.0, abs=1.5)


def test_no_load_is_refused_in_words_and_no_cooling_is_none() -> None:
    t, T, eps = run(0.0)
    with pytest.raises(ValueError, match="a one-way wire keeps its shape as it cools"):
        fit_cooling_run(t, T, eps, LoadParams(), 0.0, PRIOR)
    t, T, eps = run(140.0, cool=False)
    assert fit_cooling_run(t, T, eps, LoadParams(sigma_MPa=140.0), 0.0, PRIOR) is None


def test_the_calibration_record_keeps_the_fit_or_says_why_not() -> None:
    t, T, eps = run(140.0)
    record, wire, sds = cooling_record(t, T, eps, LoadParams(sigma_MPa=140.0), 0.0, PRIOR)
    assert record is not None and record["fitted"] is True and record["reason"] == ""
    assert wire.M_s_C == pytest.approx(35.0, abs=0.1) and set(sds) == {"M_s_C", "M_f_C", "C_M_MPa_per_C"}
    record, wire, sds = cooling_record(t, T, eps, LoadParams(), 0.0, PRIOR)
    assert record is not None and record["fitted"] is False and "keeps its shape" in str(record["reason"])
    assert wire == PRIOR and sds == {}
    t, T, eps = run(140.0, cool=False)
    assert cooling_record(t, T, eps, LoadParams(sigma_MPa=140.0), 0.0, PRIOR) == (None, PRIOR, {})


def test_a_wire_that_cools_back_along_its_heating_curve_is_not_used() -> None:
    # What the simulated single wire does today (no hysteresis): the paper's heating law both ways.
    T = np.concatenate(
        [
            22 + 0.5 * np.arange(0, 116, DT),
            np.full(500, 80.0),
            22 + 58 * np.exp(-0.047 * np.arange(0, 90, DT)),
        ]
    )
    t = np.arange(T.size) * DT
    eps = np.round(constitutive.strain(T, np.full(T.shape, 140.0), PRIOR) / QUANTUM) * QUANTUM
    record, wire, sds = cooling_record(t, T, eps, LoadParams(sigma_MPa=140.0), 0.0, PRIOR, heating_rms=2e-5)
    assert record is not None and record["fitted"] is False
    assert "does not follow the hysteretic model" in str(record["reason"])
    assert wire == PRIOR and sds == {}
