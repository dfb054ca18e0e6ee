"""Force sensing's honesty on the one-way wire: the run table's stress against the true load.

    python -m benchmarks.stress_sensing [--seeds 2] [--loads 0 140]

Runs examples/steps_paper.json (heating in steps, 35 to 60 °C) with the paper's and the
model controller, and a heating-cooling-heating (58, 30, 52 °C), on the default simulated
rig under a constant load, and prints per run: the share of ticks sensed, the sensed range,
the median sd and the z-scores |sensed - true| / sd (median, 90th percentile, max, share
under 2 and 3), and the share sensed after the first cooling (1 °C below the running
maximum: 0 is right, the wire keeps the first heating's shape).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from smalab.backend import derived, headless
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.schedule import period_ticks
from smalab.backend.trajectories import parse_json, sample
from smalab.sim.params import LoadParams, RigParams

STEPS = Path(__file__).resolve().parents[1] / "examples" / "steps_paper.json"
HEAT_COOL = {
    "kind": "steps",
    "steps": [{"T_C": 58, "hold_s": 25}, {"T_C": 30, "hold_s": 25}, {"T_C": 52, "hold_s": 15}],
}


def one(load_MPa: float, traj: object, controller: ControllerName, seed: int) -> str:
    rig = RigParams(load=LoadParams(sigma_MPa=load_MPa))
    setup = headless.RunSetup(rig=rig, seed=seed, controller=controller)
    table = headless.run([sample(parse_json(traj), setup.limits())], setup).table
    per = period_ticks(setup.period_ms, rig.tick_s)
    s, sd = derived.stress(table.T_meas_C, table.encoder_counts, rig, setup.model_wire, per)
    s, sd = s[:, 0], sd[:, 0]
    T = table.T_meas_C[:, 0]
    ok = np.isfinite(s)
    cooled = np.flatnonzero(T < np.maximum.accumulate(T) - 1.0)
    after = float(ok[cooled[0] :].mean()) if len(cooled) else float("nan")
    if not ok.any():
        return f"sensed 0.00, after cooling {after:.2f}"
    z = np.abs(s[ok] - load_MPa) / sd[ok]
    return (
        f"sensed {ok.mean():.2f}, {np.min(s[ok]):7.1f}..{np.max(s[ok]):6.1f} MPa, "
        f"sd {np.median(sd[ok]):.2f} MPa, "
        f"z median {np.median(z):.2f} p90 {np.percentile(z, 90):.2f} max {np.max(z):.2f}, "
        f"<2: {np.mean(z < 2):.3f} <3: {np.mean(z < 3):.3f}, after cooling {after:.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--loads", type=float, nargs="+", default=[0.0, 140.0])
    args = ap.parse_args()
    steps = json.loads(STEPS.read_text())
    t0 = time.perf_counter()
    runs: list[tuple[str, object, ControllerName]] = [
        ("steps_paper paper", steps, "paper"),
        ("steps_paper model", steps, "model"),
        ("heat-cool-heat paper", HEAT_COOL, "paper"),
    ]
    for load in args.loads:
        for name, traj, ctrl in runs:
            for seed in range(args.seeds):
                print(f"{load:5.0f} MPa {name:22s} seed {seed}: {one(load, traj, ctrl, seed)}", flush=True)
    print(f"{time.perf_counter() - t0:.0f} s wall")


if __name__ == "__main__":
    main()
