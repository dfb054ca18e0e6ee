"""The `planned` controller: its plan's gradient, its purity, that its plan tracks better than
`model`, and that its default strain weight trades temperature for strain."""

from __future__ import annotations

import numpy as np
import pytest

from smalab.backend import batch, batch_members, headless
from smalab.backend.control import controllers
from smalab.backend.control.heating_plan import PlanModel, plan_heating
from smalab.backend.control.planned import PlannedGains
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import Sampled, parse_json, sample
from smalab.sim.params import ThermalParams

# A ramp of 0.2 °C/s sampled every 2 s: a staircase of 0.4 °C steps, as the polynomials' are.
RAMP = {"kind": "polynomial", "coefficients": [38.0, 0.2], "duration_s": 30.0, "sample_s": 2}


def _ref(period_ms: float = 20.0) -> Sampled:
    return sample(parse_json(RAMP), RunSetup(period_ms=period_ms).limits())


def _model(lag_weight: float, strain_weight: float = 0.0) -> PlanModel:
    return PlanModel(
        _ref(),
        ambient_C=22.0,
        current_A=2.0,
        period_ms=20.0,
        sensor_lag_s=0.3,
        th=ThermalParams(),
        start_C=38.0,
        lag_weight=lag_weight,
        strain_weight=strain_weight,
    )


@pytest.mark.parametrize(("lag_weight", "strain_weight"), [(0.0, 0.0), (0.5, 0.0), (0.1, 0.3)])
def test_the_plans_gradient_is_the_losss_derivative(lag_weight: float, strain_weight: float) -> None:
    model = _model(lag_weight, strain_weight)
    rng = np.random.default_rng(0)
    # Widths inside (0, ticks) and off whole ticks, where the loss is smooth.
    w = np.clip(model.hist[0] * model.tpp + rng.uniform(-1, 1, model.n_per), 0.3, model.tpp - 0.3)
    _, grad = model.loss(w)
    for _ in range(3):
        d = rng.standard_normal(model.n_per) * 1e-5
        numeric = (model.loss(w + d)[0] - model.loss(w - d)[0]) / 2
        assert float(grad @ d) == pytest.approx(numeric, rel=1e-4)


def test_the_plan_is_pure_and_better_than_holding() -> None:
    kwargs = {
        "ambient_C": 22.0,
        "current_A": 2.0,
        "period_ms": 20.0,
        "sensor_lag_s": 0.3,
        "th": ThermalParams(),
        "start_C": 38.0,
        "iterations": 150,
    }
    a, b = plan_heating(_ref(), **kwargs), plan_heating(_ref(), **kwargs)  # type: ignore[arg-type]
    assert np.array_equal(a.width_ms, b.width_ms)
    assert len(a.width_ms) == 1500 and np.all((a.width_ms >= 0) & (a.width_ms <= 20.0))
    held = _model(0.0)
    w0 = np.full(held.n_per, held.hist[0] * held.tpp)
    rms_held = float(np.sqrt(held.loss(w0)[0] / len(held.sampled)))
    assert a.rms_C < 0.5 * rms_held  # holding the first value's power never follows the ramp


def _staircase_figures(controller: str) -> tuple[float, float]:
    setup = RunSetup(controller=controller, seed=3, preheat=True, period_ms=20.0)  # type: ignore[arg-type]
    m = headless.run([sample(parse_json(RAMP), setup.limits())], setup).metrics[0]
    assert m.rms_temperature_error_C is not None and m.rms_strain_error is not None
    return m.rms_temperature_error_C, m.rms_strain_error


def test_planned_tracks_a_staircase_better_than_model_without_its_strain_weight(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The plan's tracking alone (plan_strain_weight 0): better than `model`'s."""
    model_T, _ = _staircase_figures("model")
    monkeypatch.setattr(controllers, "PlannedGains", lambda: PlannedGains(plan_strain_weight=0.0))
    planned_T, _ = _staircase_figures("planned")
    assert planned_T < 0.95 * model_T, (planned_T, model_T)


def test_planned_with_its_default_strain_weight_trades_temperature_for_strain() -> None:
    """The default weight (0.16) gives up some tracking where the strain is sensitive (38-44 °C
    here): the strain figure well below `model`'s, the temperature figure not far above it."""
    model_T, model_eps = _staircase_figures("model")
    planned_T, planned_eps = _staircase_figures("planned")
    assert planned_eps < 0.8 * model_eps, (planned_eps, model_eps)
    assert planned_T < 1.5 * model_T, (planned_T, model_T)


def test_without_a_preheat_it_heats_from_the_room_and_tracks() -> None:
    setup = RunSetup(controller="planned", seed=1, preheat=False, period_ms=20.0)
    m = headless.run([sample(parse_json(RAMP), setup.limits())], setup).metrics[0]
    assert m.rms_temperature_error_C is not None and m.rms_temperature_error_C < 0.2
    assert m.counted_s > 15.0


def test_the_batch_simulator_refuses_it_in_words() -> None:
    setup = RunSetup(controller="planned", period_ms=20.0)
    with pytest.raises(ValueError, match="choose paper or model"):
        batch.run_batch([batch_members.Member(refs=(_ref(),), setup=setup)])


def test_a_step_sequence_is_left_to_the_model_controller() -> None:
    steps = {"kind": "steps", "steps": [{"T_C": 35.0, "hold_s": 20.0}, {"T_C": 40.0, "hold_s": 20.0}]}
    tables = {}
    for controller in ("model", "planned"):
        setup = RunSetup(controller=controller, seed=2, period_ms=20.0)  # type: ignore[arg-type]
        tables[controller] = headless.run([sample(parse_json(steps), setup.limits())], setup).table
    assert np.array_equal(tables["model"].switch, tables["planned"].switch)


def test_the_strain_weight_keeps_the_wire_near_its_rtd_where_the_strain_is_sensitive() -> None:
    """strain_weight weighs the wire's lead over its RTD by the model wire's strain slope
    (60 times larger at 40 °C than at 62 °C): the plan's strain error falls, and the
    weight per sample follows the slope."""
    from smalab.backend.control.heating_plan import strain_slope
    from smalab.sim.params import WireParams

    weighted = _model(0.0, 0.5)
    slope = strain_slope(weighted.ref_rise + 22.0, WireParams(), 0.0)
    assert np.allclose(weighted.lag_weight, 0.5 * (slope / 1e-3) ** 2)
    at_40, at_62 = strain_slope(np.array([40.0, 62.0]), WireParams(), 0.0)
    assert at_40 < at_62 < 0 and abs(at_40) > 20 * abs(at_62)
    kwargs = {
        "ambient_C": 22.0,
        "current_A": 2.0,
        "period_ms": 20.0,
        "sensor_lag_s": 0.3,
        "th": ThermalParams(),
        "start_C": 38.0,
        "iterations": 150,
    }
    strain_err = {}
    for w in (0.0, 0.5):
        plan = plan_heating(_ref(), strain_weight=w, **kwargs)  # type: ignore[arg-type]
        _, _, T, m = weighted.simulate(plan.width_ms / 2.0)
        i = weighted.sampled
        strain_err[w] = float(np.sqrt(np.mean(np.square(slope * (T[i] - m[i])))))
    assert strain_err[0.5] < 0.8 * strain_err[0.0], strain_err


def test_it_hands_the_rig_whole_ticks_and_carries_what_rounding_leaves() -> None:
    """The rig lays whole 2 ms ticks; rounded each period on its own, the plan's widths
    would be a bias the plant integrates (0.145 °C on the 7th-order, docs/tuning.md), so
    the controller carries each rounding's remainder: the applied widths' running sum stays
    within one tick of the plan's."""
    from smalab.backend.control.planned import PlannedGains, planned_step

    th = ThermalParams()
    plan = plan_heating(
        _ref(),
        ambient_C=22.0,
        current_A=2.0,
        period_ms=20.0,
        sensor_lag_s=0.3,
        th=th,
        start_C=38.0,
        iterations=100,
    )
    gains = PlannedGains(feedback_gain=0.0, ki_per_s=0.0)
    state = None
    applied, planned = [], []
    for p in range(len(plan.width_ms)):
        state, terms = planned_step(
            state,
            gains,
            plan,
            t_s=p * plan.period_s,
            T_meas_C=float(plan.T_lagged_C[p]),
            model_width_ms=0.0,
            ambient_C=22.0,
            current_A=2.0,
            sensor_lag_s=0.3,
            th=th,
        )
        applied.append(terms.width_ms)
        planned.append(terms.plan_width_ms)
    a = np.asarray(applied)
    assert np.allclose(a / 2.0, np.round(a / 2.0))  # whole 2 ms ticks
    drift = np.cumsum(a) - np.cumsum(planned)
    assert np.max(np.abs(drift)) <= 1.0 + 1e-9  # within half a tick either way
    assert np.any(
        np.abs(np.asarray(planned) / 2.0 - np.round(np.asarray(planned) / 2.0)) > 0.1
    )  # not trivial
