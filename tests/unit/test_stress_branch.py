"""Force sensing on the one-way wire: sensed only on the heating branch the inversion assumes
(calibration.heating_branch), within its sd of the truth there, NaN elsewhere (a cooling, the
idle wire), the same in any batching of the telemetry."""

from __future__ import annotations

import functools

import numpy as np

from smalab.backend import derived, headless
from smalab.backend.api.telemetry_batch import Sensing, StressSensor
from smalab.backend.control.schedule import period_ticks
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import StepsTrajectory, sample
from smalab.sim.params import LoadParams, RigParams

# A heating to 58 °C (through most of the transformation), a cooling to 30 °C (2 °C above
# M_f: 97 % martensite again, twinned where the load does not detwin it), a heating again to
# 52 °C: the second heating's strain is not the heating law's.
HEAT_COOL = {
    "kind": "steps",
    "steps": [{"T_C": 58, "hold_s": 25}, {"T_C": 30, "hold_s": 25}, {"T_C": 52, "hold_s": 15}],
}


@functools.cache
def _run(load_MPa: float, seed: int = 0) -> tuple[RunTable, RigParams, int]:
    rig = RigParams(load=LoadParams(sigma_MPa=load_MPa))
    setup = headless.RunSetup(rig=rig, seed=seed)
    ref = sample(StepsTrajectory.model_validate(HEAT_COOL), setup.limits())
    table = headless.run([ref], setup).table
    return table, rig, period_ticks(setup.period_ms, rig.tick_s)


def _table_stress(load_MPa: float) -> tuple[np.ndarray, np.ndarray, RunTable]:
    table, rig, per = _run(load_MPa)
    s, sd = derived.stress(table.T_meas_C, table.encoder_counts, rig, rig.true_wire, per)
    return s[:, 0], sd[:, 0], table


def _first_cooling(table: RunTable) -> int:
    """The first tick the reading falls 1 °C below its running maximum."""
    T = table.T_meas_C[:, 0]
    return int(np.flatnonzero(T < np.maximum.accumulate(T) - 1.0)[0])


def test_unloaded_run_is_near_zero_or_not_sensed() -> None:
    s, sd, table = _table_stress(0.0)
    ok = np.isfinite(s)
    assert 0.1 < ok.mean() < 0.6  # the first heating's transformation, not the rest
    z = np.abs(s[ok]) / sd[ok]
    assert float(np.max(np.abs(s[ok]))) < 15.0  # not -600 MPa
    assert float(np.mean(z < 2.0)) > 0.9 and float(np.max(z)) < 3.5
    cool = _first_cooling(table)
    assert not ok[cool:].any()  # the cooled wire and its second heating keep the first heating's shape


def test_loaded_run_is_sensed_where_transforming_within_its_sd() -> None:
    s, sd, table = _table_stress(140.0)
    ok = np.isfinite(s)
    cool = _first_cooling(table)
    assert ok[:cool].mean() > 0.2  # above A_s + sigma / C_A = 44.2 °C
    z = np.abs(s[ok] - 140.0) / sd[ok]
    assert float(np.mean(z < 2.0)) > 0.9 and float(np.max(z)) < 3.5
    # 140 MPa detwins only part of the new martensite (sigma_f^cr = 170 MPa): not the heating
    # law's state again, so nothing after the cooling.
    assert not ok[cool:].any()


def test_the_idle_wire_after_a_run_is_not_sensed_and_batching_does_not_matter() -> None:
    table, rig, per = _run(0.0)
    T, counts = table.T_meas_C, table.encoder_counts
    n = len(T)
    idle = n // 2  # the run ends here: the rows after are idle (run_id 0), the wire still hot
    run_id = np.where(np.arange(n) < idle, 7, 0)
    sensing = Sensing(rig.true_wire)
    whole = StressSensor(rig, per, from_start=False)
    pre = np.zeros(5, dtype=np.int64)  # idle rows before the run: its start is seen
    ws, wsd = whole(np.r_[T[:5], T], np.r_[counts[:5], counts], sensing, np.r_[pre, run_id])
    ws, wsd = ws[5:], wsd[5:]
    sensor = StressSensor(rig, per, from_start=False)
    sensor(T[:5], counts[:5], sensing, pre)
    parts = [sensor(T[i : i + 41], counts[i : i + 41], sensing, run_id[i : i + 41]) for i in range(0, n, 41)]
    # NaN where NaN; the moving means' sums differ in the last digits with the batching
    np.testing.assert_allclose(np.concatenate([p[0] for p in parts]), ws, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(np.concatenate([p[1] for p in parts]), wsd, rtol=1e-9, atol=1e-8)
    assert np.isfinite(ws[:idle]).any()
    assert not np.isfinite(ws[idle:]).any()  # idle: the history is not the heating law's
    ok = np.isfinite(ws[:, 0])
    assert float(np.max(np.abs(ws[ok, 0]) / wsd[ok, 0])) < 3.5
    # Joined midway (no run start seen): nothing is sensed, rather than a guess.
    late = StressSensor(rig, per, from_start=False)
    assert not np.isfinite(late(T[:idle], counts[:idle], sensing, run_id[:idle])[0]).any()


# Run A holds 70 °C for 20 s; run B, queued behind it, 50 °C for 15 s then 68 °C for 20 s.
A_THEN_B = {
    "kind": "steps",
    "steps": [{"T_C": 70, "hold_s": 20}, {"T_C": 50, "hold_s": 15}, {"T_C": 68, "hold_s": 20}],
}
A_S = 20.0  # run A's length, s


def test_a_run_queued_behind_another_is_sensed_by_the_stored_runs_rule() -> None:
    """The period means restart at a run's start: the first sensed tick of run B is not a mean
    over run A's rows inverted on B's fresh branch (129 MPa, sd 1.3, under 140 MPa)."""
    rig = RigParams(load=LoadParams(sigma_MPa=140.0))
    setup = headless.RunSetup(rig=rig)
    table = headless.run([sample(StepsTrajectory.model_validate(A_THEN_B), setup.limits())], setup).table
    per = period_ticks(setup.period_ms, rig.tick_s)
    T, counts = table.T_meas_C, table.encoder_counts
    n, cut = len(T), round(A_S / rig.tick_s)  # cut: run B's first row
    run_id = np.where(np.arange(n) < cut, 1, 2)
    sensing = Sensing(rig.true_wire)
    sensor = StressSensor(rig, per, from_start=False)
    sensor(T[:5], counts[:5], sensing, np.zeros(5, dtype=np.int64))  # idle before A: its start seen
    # Batches that end just before, at and just after B's start, and a period into B.
    edges = sorted({0, n, *range(37, n, 97), cut - 1, cut, cut + 1, cut + per - 1, cut + per + 3})
    parts = [
        sensor(T[lo:hi], counts[lo:hi], sensing, run_id[lo:hi])
        for lo, hi in zip(edges[:-1], edges[1:], strict=True)
    ]
    live, live_sd = (np.concatenate([p[k] for p in parts])[:, 0] for k in (0, 1))
    for lo, hi in ((0, cut), (cut, n)):
        s, sd = (a[:, 0] for a in derived.stress(T[lo:hi], counts[lo:hi], rig, rig.true_wire, per))
        v, v_sd = live[lo:hi], live_sd[lo:hi]
        ok = np.isfinite(v)
        if np.isfinite(s).any():  # the reference: the stored run, within its sd of the load
            assert float(np.max(np.abs(s[np.isfinite(s)] - 140.0) / sd[np.isfinite(s)])) < 3.5
        if ok.any():
            assert float(np.max(np.abs(v[ok] - 140.0) / v_sd[ok])) < 3.5
        assert not ok[: per - 1].any()  # the run's first period not yet full: as the stored run's first block
        # Once full, the period is the stored run's first block: its value and sd.
        np.testing.assert_allclose([v[per - 1], v_sd[per - 1]], [s[0], sd[0]], rtol=1e-9, equal_nan=True)
    assert np.isfinite(live[:cut]).any()  # run A's hold is sensed
