"""Recovery of M_s, M_f, C_M by the cooling-branch fit from simulated runs, over seeds
(docs/calibration.md §2a).

    python -m benchmarks.cooling_fit_recovery [--seeds 5]

Each run is a headless run of the single-wire simulated rig (its wire one-way with
hysteresis, sim/hysteresis.py) with truth M_s 35, M_f 24 °C, C_M 9 MPa/°C against the
prior 37 / 28 / 8, under a constant load, the `model` controller: a 0.11 °C/s ramp
30 -> 75 °C, a 20 s hold, then a table 23.5 + 51.5 e^(-0.04 t) °C for 150 s (a little
slower than passive cooling), the rig's RTD (lag 0.3 s, noise 0.02 °C at 50 Hz in 0.01 °C
steps) and encoder (4096 counts per turn). It is fitted as the instrument fits a run
(Instrument.calibrate_constitutive): the heating fit (experiment.fit_constitutive_run), then
cooling_fit.cooling_record on the same run with the heating fit's wire. For each load and
parameter: the max |error|, the mean stated sd, and the share of seeds with |error| < 2 sd.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from benchmarks.machine import describe
from smalab.backend import headless
from smalab.backend.calibration.cooling_fit import cooling_record
from smalab.backend.calibration.experiment import fit_constitutive_run
from smalab.backend.headless import RunSetup
from smalab.backend.trajectories import parse_json, sample
from smalab.sim.params import LoadParams, WireParams

PRIOR = WireParams()
TRUE = replace(PRIOR, M_s_C=35.0, M_f_C=24.0, C_M_MPa_per_C=9.0)
DOWN = np.arange(0.0, 151.0, 5.0)
HEAT_COOL = {
    "kind": "table",
    "t_s": [0.0, 20.0, 420.0, 440.0, *(450.0 + DOWN).tolist()],
    "values": [30.0, 30.0, 75.0, 75.0, *(23.5 + 51.5 * np.exp(-0.04 * DOWN)).tolist()],
}


def simulated_run(sigma: float, seed: int) -> tuple[RunSetup, np.ndarray, np.ndarray, np.ndarray]:
    """HEAT_COOL on the sim rig with the TRUE wire under a constant sigma MPa: the setup, and
    the run's t (s), reading (°C) and encoder strain (tests/unit/test_cooling_fit_run.py too)."""
    base = RunSetup()
    rig = replace(base.rig, true_wire=TRUE, load=LoadParams(sigma_MPa=sigma))
    setup = replace(base, rig=rig, controller="model", seed=seed)
    table = headless.run([sample(parse_json(HEAT_COOL), setup.limits())], setup).table
    return setup, table.t_s, table.T_meas_C[:, 0], table.strain_measured[:, 0]


def fit_simulated(sigma: float, seed: int) -> dict[str, object] | None:
    """One simulated run's cooling record (None: no cooling branch)."""
    setup, t, T, eps = simulated_run(sigma, seed)
    rig = setup.rig
    lag = setup.plant_knowledge().sensor_lag_s
    cmp = fit_constitutive_run(t, T, eps, rig.load, lag, PRIOR)
    best = cmp.tanaka if cmp.better == "tanaka" else cmp.liang_rogers
    record, _, _ = cooling_record(t, T, eps, rig.load, lag, best.wire, best.residual_rms)
    return record


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(describe())
    print("| load, MPa | parameter | truth | max abs error | mean sd | within 2 sd | fitted |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for sigma in (120.0, 140.0, 50.0):
        rows: dict[str, list[tuple[float, float, bool]]] = {}
        for seed in range(args.seeds):
            record = fit_simulated(sigma, seed)
            assert record is not None and record["fitted"], record
            params = record["params"]
            assert isinstance(params, dict)
            for name, p in params.items():
                rows.setdefault(name, []).append((p["value"] - getattr(TRUE, name), p["sd"], p["fitted"]))
        for name, r in rows.items():
            err = np.array([e for e, _, _ in r])
            sd = np.array([s for _, s, _ in r])
            fitted = all(f for _, _, f in r)
            within = float(np.mean(np.abs(err) < 2 * sd)) if fitted else float("nan")
            print(
                f"| {sigma:g} | {name} | {getattr(TRUE, name):g} | {np.max(np.abs(err)):.3g} | "
                f"{np.mean(sd):.3g} | {within:.1f} | {'yes' if fitted else 'no (prior)'} |"
            )
    print(f"wall {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
