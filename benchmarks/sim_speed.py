"""The simulated rig's speed headless, in multiples of real time.

    python -m benchmarks.sim_speed [--repeats 7]

Runs the paper-like step sequence (300 s of rig time) with the paper's
controller on one wire and on four wires sharing the supply, several times,
and prints the median and the spread of (simulated seconds / wall seconds).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

from benchmarks.machine import describe
from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample

STEPS = Path(__file__).resolve().parents[1] / "examples" / "steps_paper.json"


def speed(n_wires: int, repeats: int) -> list[float]:
    setup = RunSetup()
    setup = replace(setup, rig=replace(setup.rig, n_wires=n_wires))
    ref = sample(parse_json(json.loads(STEPS.read_text())), setup.limits())
    run([ref] * n_wires, setup)  # warm-up
    ratios = []
    for seed in range(repeats):
        t0 = time.perf_counter()
        run([ref] * n_wires, replace(setup, seed=seed))
        ratios.append(ref.duration_s / (time.perf_counter() - t0))
    return ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    for n in (1, 4):
        r = sorted(speed(n, args.repeats))
        print(
            f"{n} wire{'s' if n > 1 else ' '}: median {statistics.median(r):7.0f}x real time  "
            f"(min {r[0]:.0f}x, max {r[-1]:.0f}x, {len(r)} runs of 300 s)"
        )


if __name__ == "__main__":
    main()
