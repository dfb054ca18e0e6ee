"""How much the RTD's noise biases the model strain (backend.derived.model_strain).

The model wire's heating branch only transforms further, so it follows the running
maximum of the reading: noise (0.02 °C sd) ratchets the model's temperature up and its
strain down. This runs the default simulated rig open loop (heat, hold with the PWM's
ripple, cool) and prints the model strain's RMS and mean error against the plant's true
strain, with the noisy reading, the same rig with a noiseless RTD, and the noisy reading
through a moving mean of k conversions (the least filtering that removes the bias, if any),
and the ratchet itself (the noisy reading's model strain minus the noiseless one's).

    .venv/bin/python -m benchmarks.model_strain_ratchet
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from smalab.backend import derived
from smalab.sim.params import LoadParams, RigParams
from smalab.sim.rig import SimRig, conversion_ticks


def profile(n_period: int = 100) -> np.ndarray:
    """Ticks: 20 s at 60 %, 40 s at 32 % (a hold near the transformation), 30 s off."""
    duty = np.concatenate([np.full(100, 0.60), np.full(200, 0.32), np.zeros(150)])
    phase = np.arange(n_period)
    return np.concatenate([phase < round(d * n_period) for d in duty])[:, None]


def moving_mean_of_conversions(T: np.ndarray, conv: int, k: int) -> np.ndarray:
    """The reading averaged over its last k conversions (held between them), causal."""
    if k <= 1:
        return T
    held = T[::conv]
    c = np.cumsum(np.concatenate([np.zeros((1, T.shape[1])), held]), axis=0)
    lo = np.maximum(np.arange(len(held)) + 1 - k, 0)
    mean = (c[np.arange(len(held)) + 1] - c[lo]) / (np.arange(len(held)) + 1 - lo)[:, None]
    return np.repeat(mean, conv, axis=0)[: len(T)]


def main() -> None:
    for sigma in (0.0, 80.0):
        rig = RigParams(load=LoadParams(kind="constant", sigma_MPa=sigma))
        sw = profile()
        rows = []
        for seed in range(5):
            noisy = SimRig(rig, seed=seed).step(sw)
            clean = SimRig(replace(rig, rtd=replace(rig.rtd, noise_C=0.0)), seed=seed).step(sw)
            conv = conversion_ticks(rig)
            cases = {"noiseless RTD": clean.T_meas_C, "noisy": noisy.T_meas_C}
            for k in (2, 4, 8):
                cases[f"noisy, mean of {k} conversions"] = moving_mean_of_conversions(noisy.T_meas_C, conv, k)
            row = {}
            for name, T in cases.items():
                eps, _ = derived.model_strain(T, rig, rig.true_wire)
                d = eps - noisy.strain_true if name != "noiseless RTD" else eps - clean.strain_true
                row[name] = (float(np.sqrt(np.mean(d**2))), float(np.mean(d)))
            ratchet = derived.model_strain(noisy.T_meas_C, rig, rig.true_wire)[0]
            ratchet = ratchet - derived.model_strain(clean.T_meas_C, rig, rig.true_wire)[0]
            row["the ratchet: noisy - noiseless model"] = (
                float(np.sqrt(np.mean(ratchet**2))),
                float(np.mean(ratchet)),
            )
            rows.append(row)
        print(f"load {sigma:g} MPa (constant), 5 seeds, model strain - true strain over the run:")
        for name in rows[0]:
            rms = np.mean([r[name][0] for r in rows])
            mean = np.mean([r[name][1] for r in rows])
            print(f"  {name:38s} rms {rms:.3e}  mean {mean:+.3e}")


if __name__ == "__main__":
    main()
