"""Calibration fits on the simulated rig with known (and changed) parameters.

Tolerances are stated next to each assertion; they are several times the spread seen
over seeds (benchmarks/calibration_recovery.py gives the full table). Segments are
short here (hold 60 s = 2.8 / a2) to keep the file fast; the fit extrapolates the rise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from smalab.backend.calibration import constitutive_fit as cf
from smalab.backend.calibration import force
from smalab.backend.calibration import thermal_fit as tf
from smalab.backend.calibration import thermal_plan as tp
from smalab.backend.calibration import thermal_segment as ts
from smalab.backend.sim_identification import fit_plan_on_sim
from smalab.sim import constitutive, thermal
from smalab.sim.params import LoadParams, RigParams, ThermalParams, WireParams

RIG = RigParams()


def run_plan(
    rig: RigParams, plan: list[tp.PlanSegment], seed: int, hold_s: float = 60.0, cool_s: float = 15.0
) -> list[ts.SegmentFit]:
    return fit_plan_on_sim(rig, plan, seed * 100, hold_s=hold_s, cool_s=cool_s)


def test_plan_spans_x_and_stays_below_80C() -> None:
    plan = tp.default_plan(2.0, 200.0)
    x = np.array([p.x_A2 for p in plan])
    assert np.sum(x < 1.0) >= 4  # where the fast exponential lives
    assert len(set(x.round(6))) >= 8
    assert max(p.predicted_rise_C for p in plan) + 22.0 <= 80.0
    assert all(p.pulse_width_ms % 2.0 == 0 for p in plan)
    pat = tp.segment_switch(plan[3].pulse_width_ms, 200.0, 2.0, 2.0, 10.0, 3.0)
    assert pat.switch.size == round(15.0 / 0.002)
    hold = pat.switch[round(pat.t_on_s / 0.002) : round(pat.t_off_s / 0.002)]
    assert hold.mean() * 4.0 == pytest.approx(pat.x_A2)
    assert not pat.switch[: round(pat.t_on_s / 0.002)].any() and not pat.switch[-1]


@pytest.mark.parametrize(
    ("label", "rig"),
    [
        ("paper", RIG),
        (
            "changed",
            replace(
                RIG,
                ambient_C=30.0,
                thermal=ThermalParams(
                    a2_per_s=0.06, a1_c1=6.0, a1_k1_per_A2=3.0, a1_c2=4.0, a1_k2_per_A2=0.2
                ),
            ),
        ),
    ],
)
def test_thermal_identification_recovers_truth(label: str, rig: RigParams) -> None:
    th = rig.thermal
    fit = tf.fit_thermal(
        run_plan(rig, tp.default_plan(2.0, 200.0, ambient_C=rig.ambient_C, prior=th), seed=1),
        th.R_ohm,
        rig.current_A,
        configured_ambient_C=22.0,
    )
    assert fit.a2_per_s == pytest.approx(th.a2_per_s, rel=0.005)  # measured spread ~0.05 %
    assert fit.lag_s == pytest.approx(rig.rtd.lag_s, rel=0.05)  # measured bias ~1 %
    assert fit.ambient_C == pytest.approx(rig.ambient_C, abs=0.02)
    assert fit.ambient_offset_C == pytest.approx(rig.ambient_C - 22.0, abs=0.02)
    x = np.array(fit.x_A2)
    np.testing.assert_allclose(fit.rise_C, thermal.steady_rise(x, th), rtol=0.003)
    assert fit.a1.form == "two_exp", fit.a1.reason
    got = (fit.a1.c1, fit.a1.k1_per_A2, fit.a1.c2, fit.a1.k2_per_A2)
    want = (th.a1_c1, th.a1_k1_per_A2, th.a1_c2, th.a1_k2_per_A2)
    np.testing.assert_allclose(got, want, rtol=0.03)  # measured < 0.5 %
    # The identified model reproduces Eq. 11/12 over the plan's range.
    ident = tf.to_thermal_params(fit)
    xs = np.linspace(0.04, max(x), 50)
    np.testing.assert_allclose(thermal.steady_rise(xs, ident), thermal.steady_rise(xs, th), rtol=0.005)
    line = tf.to_eq13(fit)
    pred = line.slope_A2_per_C * np.array(fit.rise_C) + line.intercept_A2
    assert np.sqrt(np.mean((pred - x) ** 2)) == pytest.approx(fit.eq13_residual_rms_A2)
    assert fit.eq13_slope_sd_A2_per_C > 0 and fit.eq13_slope_A2_per_C > 0


def test_short_segment_gives_rise_with_larger_sd() -> None:
    seg = tp.default_plan()[6]
    long = run_plan(RIG, [seg], seed=2, hold_s=90.0)[0]
    short = run_plan(RIG, [seg], seed=2, hold_s=12.0, cool_s=0.0)[0]
    true = float(thermal.steady_rise(seg.x_A2, RIG.thermal))
    assert not short.reached_steady and long.reached_steady
    assert short.rise_sd_C > 5 * long.rise_sd_C
    assert abs(short.rise_C - true) < max(4 * short.rise_sd_C, 0.02 * true)
    assert abs(long.rise_C - true) < 0.003 * true


def test_model_selection_prefers_simpler_form_with_few_x() -> None:
    x = np.array([0.5, 1.5, 3.0])
    a1 = thermal.a1(x, RIG.thermal)
    sd = 1e-3 * a1
    few = tf.select_a1(x, a1, sd)
    assert few.form != "two_exp" and "two_exp not tried" in few.reason
    one = tf.select_a1(x[:1], a1[:1], sd[:1])
    assert one.form == "constant"
    # Points from a single exponential: two exponentials are not supported or not better.
    xs = np.linspace(0.1, 3.0, 9)
    single = 3.0 * np.exp(-0.15 * xs)
    rng = np.random.default_rng(0)
    pick = tf.select_a1(xs, single + rng.normal(0, 1e-3, xs.size), np.full(xs.size, 1e-3))
    assert pick.form == "one_exp", pick.reason
    assert pick.k2_per_A2 == pytest.approx(0.15, abs=0.01)


def test_combine_flags_inconsistent_values() -> None:
    ok = tf.combine(np.array([1.0, 1.01, 0.99]), np.array([0.01, 0.01, 0.01]))
    assert ok.consistent and ok.value == pytest.approx(1.0)
    bad = tf.combine(np.array([1.0, 1.2]), np.array([0.01, 0.01]))
    assert not bad.consistent and bad.sd > 0.05


SWITCH = cf.heating_ramp_switch(22.0, 85.0, 0.25, 2.0, 200.0, 0.002, RIG.thermal)


def heating(truth: WireParams, sigma_MPa: float, seed: int) -> cf.HeatingData:
    rig = replace(RIG, true_wire=truth, load=LoadParams(sigma_MPa=sigma_MPa))
    t, T, eps = cf.run_heating_on_sim(SWITCH, rig, seed)
    return cf.HeatingData(cf.correct_lag(t, T, RIG.rtd.lag_s), eps, rig.load)


@pytest.mark.parametrize(
    ("truth", "sigma"),
    [
        (WireParams(), 0.0),
        (WireParams().shifted(5.0), 50.0),
        (replace(WireParams(law="liang_rogers"), A_s_C=42.0, A_f_C=60.0), 0.0),
    ],
)
def test_constitutive_fit_recovers_truth_and_law(truth: WireParams, sigma: float) -> None:
    cmp = cf.compare_laws([heating(truth, sigma, seed=4)])
    assert cmp.better == truth.law, cmp.summary
    assert cmp.delta_aic > 100
    fit = cmp.tanaka if truth.law == "tanaka" else cmp.liang_rogers
    # Measured 0.057-0.068 °C low: the one-way wire (sim/hysteresis.py) keeps the shape of each
    # PWM period's peak, a little above the lag-corrected reading the fit uses.
    assert fit.value("A_s_C") == pytest.approx(truth.A_s_C, abs=0.1)
    assert fit.value("A_f_C") == pytest.approx(truth.A_f_C, abs=0.1)
    assert fit.value("eps_L") == pytest.approx(truth.eps_L, rel=0.005)
    assert fit.residual_rms < 6e-5  # ~ encoder quantisation plus T noise
    for name in ("C_A_MPa_per_C", "E_A_MPa", "E_M_MPa"):
        p = fit.params[name]
        assert not p.fitted and p.sd == 0 and "one stress level" in p.note


def test_several_loads_identify_C_A_and_moduli() -> None:
    truth = replace(WireParams(), C_A_MPa_per_C=20.0)
    data = [heating(truth, s, seed=5 + i) for i, s in enumerate((0.0, 60.0, 120.0))]
    fit = cf.fit_constitutive(data, "tanaka")
    assert fit.params["C_A_MPa_per_C"].fitted
    for name, rel in (("C_A_MPa_per_C", 0.02), ("E_A_MPa", 0.03), ("E_M_MPa", 0.03), ("A_s_C", 0.002)):
        assert fit.value(name) == pytest.approx(getattr(truth, name), rel=rel), name
        ripple = 0.1 if name == "A_s_C" else 0.0  # the PWM peaks' offset (see above), °C
        assert abs(fit.value(name) - getattr(truth, name)) < 5 * fit.sd(name) + ripple + 1e-9, name


def test_force_sensing_recovers_constant_load() -> None:
    rig = replace(RIG, load=LoadParams(sigma_MPa=50.0))
    t, T, eps = cf.run_heating_on_sim(SWITCH, rig, seed=6)
    Tc = cf.correct_lag(t, T, rig.rtd.lag_s)
    per = 10  # RTD samples per 200 ms period
    e_m, T_m = force.period_means(eps, per), force.period_means(Tc, per)
    est = force.sense_stress(e_m, T_m, rig.true_wire, T_sd_C=0.02, strain_sd=1e-5)
    m = est.sensed
    assert m.sum() > 50  # periods inside the transformation
    err = est.sigma_MPa[m] - 50.0
    # Low by 1.2 MPa (measured): the one-way wire keeps the shape of the PWM ripple's peaks,
    # about 0.04 °C above the period's mean temperature (x C_A 30 MPa/°C); was < 0.5 MPa.
    assert -2.0 < float(np.mean(err)) < 0.0  # MPa
    assert np.mean(np.abs(err - np.mean(err)) < 2 * est.sigma_sd_MPa[m]) > 0.9
    # Below A_s (martensite) and far above A_f the stress is not sensed: NaN, not a number.
    cold = T_m < 35.0
    assert cold.any() and not est.sensed[cold].any() and np.isnan(est.sigma_sd_MPa[cold]).all()
    # Parameter sds add to the total.
    with_p = force.sense_stress(e_m[m][:20], T_m[m][:20], rig.true_wire, param_sd={"A_s_C": 0.5})
    assert np.all(with_p.sd_from_params_MPa > 5.0)  # ~C_A * 0.5 °C
    assert np.all(with_p.sigma_sd_MPa >= with_p.sd_from_params_MPa)


def test_encoder_strain_sd_is_quantisation() -> None:
    sd = force.encoder_strain_sd(np.array([0, 100, 300]), RIG.encoder, RIG.true_wire)
    assert np.all((sd > 5e-6) & (sd < 2e-5))


def test_lag_correction_keeps_the_slope_at_the_edges() -> None:
    # A ramp of 0.5 °C/s through a 0.3 s lag reads 0.15 °C low everywhere, the first and
    # last second included (edge padding used to flatten the slope there).
    t = np.arange(0.0, 20.0, 0.002)
    T = 30.0 + 0.5 * t
    out = cf.correct_lag(t, T, 0.3)
    assert np.allclose(out - T, 0.15, atol=1e-9)


def test_a_close_comparison_of_the_laws_is_not_called_decisive() -> None:
    # Strain halfway between the two laws, read through an encoder's quantisation: each
    # plateau of one count is one error, not hundreds of independent samples.
    rng = np.random.default_rng(1)
    T = np.linspace(25.0, 80.0, 6000)
    zero = np.zeros_like(T)
    mixed = 0.565 * constitutive.strain(T, zero, WireParams()) + 0.435 * constitutive.strain(
        T, zero, WireParams(law="liang_rogers")
    )
    q = 1e-4  # strain per encoder count
    eps = np.round((mixed + rng.normal(0.0, q / 3, T.size)) / q) * q
    cmp = cf.compare_laws([cf.HeatingData(T, eps, LoadParams(sigma_MPa=0.0))])
    fit = cmp.tanaka
    assert fit.n_effective < fit.n_samples / 10
    ssr = fit.residual_rms**2 * fit.n_samples
    assert fit.aic == pytest.approx(fit.n_effective * math.log(ssr / fit.n_samples) + 2 * fit.n_free)
    assert cmp.delta_aic < 10 and "(weak)" in cmp.summary
    # With the raw sample count the same data would have read as decisive.
    assert cmp.delta_aic * fit.n_samples / fit.n_effective > 10


def test_a_run_that_never_transformed_is_refused_not_fitted() -> None:
    # Heated from 22 to 36 °C, below A_s: the strain never moved (one encoder count of noise).
    from smalab.backend.calibration.experiment import fit_constitutive_run

    t = np.arange(0.0, 120.0, 0.002)
    T = 22.0 + 14.0 * t / t[-1]
    eps = np.full_like(t, WireParams().eps_L) + np.where(np.arange(t.size) % 7 == 0, 1e-4, 0.0)
    with pytest.raises(ValueError, match="did not go through its transformation"):
        fit_constitutive_run(t, T, eps, LoadParams(sigma_MPa=0.0), 0.3, WireParams())
