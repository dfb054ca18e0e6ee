"""Force sensing on the telemetry: period means carried across batches, and a
known load recovered from simulated data within its stated sd."""

from __future__ import annotations

import numpy as np

from smalab.backend.api.telemetry_batch import MovingMean, Sensing, StressSensor
from smalab.sim.params import LoadParams, RigParams, WireParams
from smalab.sim.rig import SimRig


def test_moving_mean_runs_across_batches_and_skips_nan() -> None:
    m = MovingMean(3)
    a = m(np.array([[1.0], [2.0], [np.nan]]))
    b = m(np.array([[4.0], [5.0], [6.0]]))
    assert a.ravel().tolist() == [1.0, 1.5, 1.5]
    assert b.ravel().tolist() == [3.0, 4.5, 5.0]
    assert np.isnan(MovingMean(2)(np.array([[np.nan]]))).all()


def test_a_held_load_is_sensed_within_its_sd_in_any_batching() -> None:
    rig = RigParams(load=LoadParams(sigma_MPa=50.0))
    sim = SimRig(rig, seed=3)
    per = 100
    on = (np.arange(60_000) % per) < 37  # a steady duty that holds the wire in its transformation
    block = sim.step(on[:, None])
    T, counts = block.T_meas_C[-20_000:], block.encoder_counts[-20_000:]
    whole = StressSensor(rig, per)(T, counts, Sensing(WireParams()))
    sensor = StressSensor(rig, per)
    parts = [sensor(T[i : i + 37], counts[i : i + 37], Sensing(WireParams())) for i in range(0, len(T), 37)]
    sigma = np.concatenate([p[0] for p in parts])
    np.testing.assert_allclose(sigma, whole[0], rtol=1e-9, atol=1e-9)  # the batching does not matter
    ok = np.isfinite(sigma[per:, 0])
    assert ok.mean() > 0.99 and 50 < float(np.mean(T[:, 0])) < 62  # inside the transformation
    s, sd = sigma[per:, 0][ok], whole[1][per:, 0][ok]
    # The one-way wire (sim/hysteresis.py) keeps the shape of the hottest moment so far (the
    # PWM ripple's peaks), not of the period's mean temperature: up to C_A times the ripple's
    # peak above the mean (here 0.5-3 MPa). The sensing inverts at the running maximum plus
    # the ripple's bound (calibration.heating_branch), so the mean is within its sd of the
    # load (seen: 50.08 MPa, sd 1.23; it was 48.4 at the period mean's temperature).
    T_true = block.T_true_C[-20_000:, 0].reshape(-1, per)
    bias = WireParams().C_A_MPa_per_C * float(np.mean(T_true.max(axis=1) - T_true.mean(axis=1)))
    assert 0.5 < bias < 3.0
    sd_mean = float(np.mean(sd))
    assert abs(float(np.mean(s)) - 50.0) < sd_mean
    assert float(np.mean(np.abs(s - 50.0) < 2 * sd)) > 0.95  # the sd covers the error
    assert float(np.mean(np.abs(s - np.mean(s)) < 2 * sd)) > 0.9  # the sd covers the per-tick scatter
    raw = StressSensor(rig, 1)(T, counts, Sensing(WireParams()))[0][:, 0]
    # per tick the lagged reading's ripple scatters more (less than before the wire was one-way:
    # its strain no longer follows the ripple down, only its peaks up): 0.56 against 0.44 MPa
    assert float(np.nanstd(raw)) > 1.1 * float(np.std(s))
