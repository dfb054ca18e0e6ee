"""The cooling fit (backend/calibration/cooling_fit.py) from a simulated run, as the instrument
fits it (Instrument.calibrate_constitutive: the heating fit, then cooling_record on the same run):
the single-wire rig is one-way with hysteresis, so its cooling branch under load shows M_s, M_f
and C_M (docs/calibration.md §2a)."""

from __future__ import annotations

import pytest

from benchmarks.cooling_fit_recovery import PRIOR, TRUE, simulated_run
from smalab.backend.calibration.cooling_fit import cooling_record
from smalab.backend.calibration.experiment import fit_constitutive_run

# The benchmark's experiment (docs/calibration.md §2a): the wire off the prior by 2, 4 °C and
# 1 MPa/°C, a 0.11 °C/s ramp 30 -> 75 °C, then down a little slower than passive cooling.


def test_a_simulated_heat_cool_run_under_load_gives_back_the_rigs_cooling_parameters() -> None:
    setup, t, T, eps = simulated_run(140.0, seed=0)
    lag = setup.plant_knowledge().sensor_lag_s
    cmp = fit_constitutive_run(t, T, eps, setup.rig.load, lag, PRIOR)
    best = cmp.tanaka if cmp.better == "tanaka" else cmp.liang_rogers
    assert best.residual_rms < 1e-4  # the heating branch only (the cool-down left out)
    record, wire, sds = cooling_record(t, T, eps, setup.rig.load, lag, best.wire, best.residual_rms)
    assert record is not None and record["fitted"] is True, record
    assert record["residual_rms"] < 2 * best.residual_rms  # the wire cools as the model says
    # Measured (seed 0): M_s 35.01 ± 0.003, M_f 23.90 ± 0.06 °C, C_M 9.06 ± 0.016 MPa/°C.
    assert wire.M_s_C == pytest.approx(TRUE.M_s_C, abs=0.1)
    assert wire.M_f_C == pytest.approx(TRUE.M_f_C, abs=max(0.3, 3 * sds["M_f_C"]))
    assert wire.C_M_MPa_per_C == pytest.approx(TRUE.C_M_MPa_per_C, abs=0.5)
    assert abs(wire.M_f_C - TRUE.M_f_C) < 3 * sds["M_f_C"]
    # the prior was off by 2, 4 °C and 1 MPa/°C: the fit moved them
    assert abs(PRIOR.M_s_C - TRUE.M_s_C) > 10 * abs(wire.M_s_C - TRUE.M_s_C)


def test_no_load_the_simulated_cooling_branch_is_refused_in_words() -> None:
    setup, t, T, eps = simulated_run(0.0, seed=1)
    lag = setup.plant_knowledge().sensor_lag_s
    record, wire, sds = cooling_record(t, T, eps, setup.rig.load, lag, PRIOR)
    assert record is not None and record["fitted"] is False
    assert "keeps its shape as it cools" in str(record["reason"])
    assert wire == PRIOR and sds == {}
