"""Recovery of M_s, M_f, C_M by the cooling-branch fit, over seeds (docs/calibration.md §2a).

    python -m benchmarks.cooling_fit_recovery [--seeds 5]

The strain is made by the hysteretic wire itself (sim/hysteresis.py; the simulated
single-wire rig has no hysteresis yet, docs/joints.md) with truth M_s 35, M_f 24 °C,
C_M 9 MPa/°C against the prior 37 / 28 / 8: heat 22 -> 80 °C at 0.5 °C/s, hold 10 s,
cool passively (a2 0.047/s) for 90 s, RTD noise 0.02 °C at 50 Hz in 0.01 °C steps,
strain noise 5e-6 quantised to 3.2e-5. For each load and parameter: the max |error|,
the mean stated sd, and the share of seeds with |error| < 2 sd.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from benchmarks.machine import describe
from smalab.backend.calibration.cooling_fit import fit_cooling_run, model_strain
from smalab.sim.params import LoadParams, WireParams

PRIOR = WireParams()
TRUE = replace(PRIOR, M_s_C=35.0, M_f_C=24.0, C_M_MPa_per_C=9.0)
DT, QUANTUM = 0.02, 3.2e-5


def synthetic(sigma: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T = np.concatenate(
        [
            22 + 0.5 * np.arange(0, 116, DT),
            np.full(500, 80.0),
            22 + 58 * np.exp(-0.047 * np.arange(0, 90, DT)),
        ]
    )
    rng = np.random.default_rng(seed)
    eps = model_strain(T, np.full(T.shape, sigma), TRUE)
    eps_m = np.round((eps + rng.normal(0, 5e-6, eps.shape)) / QUANTUM) * QUANTUM
    T_m = np.round((T + rng.normal(0, 0.02, T.shape)) / 0.01) * 0.01
    return np.arange(T.size) * DT, T_m, eps_m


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
            fit = fit_cooling_run(*synthetic(sigma, seed), LoadParams(sigma_MPa=sigma), 0.0, PRIOR)
            assert fit is not None
            for name, p in fit.params.items():
                rows.setdefault(name, []).append((p.value - getattr(TRUE, name), p.sd, p.fitted))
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
