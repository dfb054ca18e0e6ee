"""The model strain carries the model wire's transformation history (backend.derived), as the
simulated rig's wire does: one-way on cooling, the plant's own strain on a noiseless run, and
the same in chunks (the live telemetry, the 3D view) as over a whole run (the run tables)."""

from __future__ import annotations

import numpy as np
import pytest

from smalab.backend import derived
from smalab.backend.api.telemetry_batch import telemetry_message
from smalab.backend.instrument.listeners import Telemetry
from smalab.backend.loop.ring import row_dtype
from smalab.backend.view3d import WireView
from smalab.sim import constitutive, geometry
from smalab.sim.params import LoadParams, RigParams, RTDParams
from smalab.sim.rig import SimRig


def heat_cool(rig: RigParams, hot_C: float = 95.0) -> np.ndarray:
    """Ambient up to hot_C and back, 20 s each way, (n, W)."""
    up = np.linspace(rig.ambient_C, hot_C, 10_000)
    return np.tile(np.concatenate([up, up[::-1]])[:, None], (1, rig.n_wires))


def test_the_model_strain_stays_at_its_lowest_on_cooling_with_no_load() -> None:
    rig = RigParams(n_wires=2, load=LoadParams(kind="constant", sigma_MPa=0.0))
    wire = rig.true_wire
    T = heat_cool(rig)
    eps, state = derived.model_strain(T, rig, wire)
    n = len(T) // 2
    assert eps[0, 0] == pytest.approx(constitutive.strain(rig.ambient_C, 0.0, wire), abs=1e-12)
    lowest = float(eps[:n, 0].min())
    assert lowest < 0.5 * float(eps[0, 0])  # it did transform
    np.testing.assert_allclose(eps[n:], lowest, atol=1e-12)  # one-way: no strain back on cooling
    # The heating law alone (the old model) gave the strain back: the history is what keeps it.
    assert float(constitutive.strain(T[-1, 0], 0.0, wire)) > 0.9 * float(eps[0, 0])
    assert state.shape == (2, 4) and state[0, 0] > 0.5  # cooled below M_f: twinned martensite again
    # `state` in is not changed, and one row (the 3D view's) is a row of the whole.
    start = derived.straight(2)
    one, _ = derived.model_strain(T[0], rig, wire, start)
    assert one.shape == (2,) and one[0] == eps[0, 0]
    np.testing.assert_array_equal(start, derived.straight(2))


@pytest.mark.parametrize("load", [LoadParams("constant", 80.0), LoadParams("spring", 60.0, 800.0)])
def test_on_a_noiseless_run_the_model_strain_is_the_plants(load: LoadParams) -> None:
    # An RTD with no lag, noise or quantisation, converting every tick: the reading is the wire's
    # temperature, so the model wire (the true wire's parameters) is the plant's wire.
    rig = RigParams(rtd=RTDParams(lag_s=0.0, noise_C=0.0, quant_C=0.0, conversion_hz=500.0), load=load)
    sim = SimRig(rig, seed=1)
    on = np.zeros((30_000, 1), dtype=bool)
    on[:12_000] = (np.arange(12_000) % 100 < 60)[:, None]  # heat 24 s at 60 %, then cool 36 s
    block = sim.step(on)
    np.testing.assert_array_equal(block.T_meas_C, block.T_true_C)
    eps, _ = derived.model_strain(block.T_meas_C, rig, rig.true_wire)
    np.testing.assert_allclose(eps, block.strain_true, atol=1e-12)
    assert float(eps.max() - eps.min()) > 0.5 * rig.true_wire.eps_L  # a real heat-cool cycle
    # and with the encoder, to its resolution (one count's strain).
    encoder = derived.encoder_strain(block.encoder_counts, rig, rig.true_wire)
    count = float(
        np.abs(np.diff(geometry.measured_strain(np.array([1000, 1001]), rig.encoder, rig.true_wire)))[0]
    )
    assert float(np.abs(eps - encoder).max()) <= count


def rows(T: np.ndarray, run_id: np.ndarray) -> np.ndarray:
    out = np.zeros(len(T), dtype=row_dtype(T.shape[1]))
    out["T_meas_C"] = T
    out["run_id"] = run_id
    out["tick"] = np.arange(len(T))
    return out


def test_chunked_equals_whole_per_run_and_wire() -> None:
    rig = RigParams(n_wires=2, load=LoadParams(kind="constant", sigma_MPa=80.0))
    wire = rig.true_wire
    rng = np.random.default_rng(3)
    T = heat_cool(rig)
    T[:, 1] = T[::-1, 1]  # the second wire its own history: hot first
    T = T + 0.05 * rng.standard_normal(T.shape)
    run_id = np.repeat([0, 7, 8], [3_000, 9_000, len(T) - 12_000])  # idle, run 7, run 8
    whole = np.concatenate(
        [derived.model_strain(T[run_id == r], rig, wire)[0] for r in (0, 7, 8)]  # each from STRAIGHT
    )
    # The derived state carried by hand, chunk by chunk, within run 7.
    r7 = T[run_id == 7]
    state = None
    parts = []
    for chunk in np.array_split(r7, 37):
        eps, _, state = derived.strains(chunk, np.zeros(chunk.shape, dtype=np.int64), rig, wire, state)
        parts.append(eps)
    np.testing.assert_array_equal(np.concatenate(parts), whole[run_id == 7])
    # The live telemetry in batches of uneven sizes, the run changing mid-batch.
    model = derived.ModelStrains(rig, wire)
    cuts = np.cumsum(rng.integers(1, 700, 200))
    cuts = cuts[cuts < len(T)]
    live = [
        np.array(telemetry_message(rows(T[lo:hi], run_id[lo:hi]), rig, wire, model=model).strain_model).T
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(T)], strict=True)
    ]
    np.testing.assert_array_equal(np.concatenate(live), whole)


def test_the_3d_view_bends_the_live_wire_by_its_history() -> None:
    rig = RigParams(n_wires=2, load=LoadParams(kind="constant", sigma_MPa=0.0))
    wire = rig.true_wire
    view = WireView(rig, wire, port=0)  # not started: its listener and shapes alone
    T = heat_cool(rig)
    run_id = np.full(len(T), 3)
    whole, _ = derived.model_strain(T, rig, wire)
    for lo in range(0, len(T), 250):
        view.listener(Telemetry(rows(T[lo : lo + 250], run_id[lo : lo + 250])))
    assert view._latest is not None
    np.testing.assert_array_equal(view._latest["eps"], whole[-1])
    shapes = view.shapes_for(view._latest["T"], None, view._latest["eps"])
    # Cooled back to ambient, the one-way wire stays bent as it was hot (no load),
    # not as the straightened wire at ambient (the heating law with no history).
    assert shapes[0].kappa_model_per_mm == pytest.approx(view._kappa(float(whole[-1, 0])))
    assert shapes[0].kappa_model_per_mm != pytest.approx(view.shapes_for(T[-1], None)[0].kappa_model_per_mm)
