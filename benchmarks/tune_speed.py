"""Tuning the paper's controller on a 120 s polynomial with 1,000 candidate gain sets.

    python -m benchmarks.tune_speed [--budget 1000] [--robust 1] [--threads 2]

Tunes on the 7th-order polynomial (examples/poly7_heating.json, with the
preheat), holds out the 6th-order one and the step sequence, and prints the
wall time of the search, the found gains and the figures (median and worst
over the plant draws) of the found and the paper's gains, searched and held out.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from benchmarks.machine import describe
from smalab.backend.batch import run_batch
from smalab.backend.batch_members import Member
from smalab.backend.headless import RunSetup
from smalab.backend.sweep_runners import LocalRunner
from smalab.backend.trajectories import parse_json, sample
from smalab.backend.tuning import TuneRequest, tune

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=1000)
    parser.add_argument("--robust", type=int, default=1)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--controller", default="paper", choices=("paper", "model"))
    args = parser.parse_args()
    print(f"machine: {describe()}")
    setup = RunSetup()

    def ref(name: str) -> object:
        return sample(parse_json(json.loads((EXAMPLES / name).read_text())), setup.limits())

    train = (ref("poly7_heating.json"),)
    hold = (ref("poly6_heating.json"), ref("steps_paper.json"))
    run_batch([Member(train, setup)])  # compile or load the compiled loop first
    req = TuneRequest(
        train,  # type: ignore[arg-type]
        controller=args.controller,
        budget=args.budget,
        robust=args.robust,
        holdout=hold,  # type: ignore[arg-type]
        setup=setup,
    )
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    res = tune(req, LocalRunner(args.threads))
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    print(
        f"{res.evaluations} candidates x {args.robust} draw(s) on {args.threads} thread(s): "
        f"{wall:.1f} s wall "
        f"(load average {load0[0]:.2f} before, {load1[0]:.2f} after)"
    )
    names = [n for n in res.gains if res.gains[n] != res.current_gains[n]]
    print("found gains: " + ", ".join(f"{n} {res.gains[n]:.6g}" for n in names))
    for label, f in (
        ("poly7 (searched), found  ", res.found),
        ("poly7 (searched), current", res.current),
        ("held out, found          ", res.holdout_found),
        ("held out, current        ", res.holdout_current),
    ):
        assert f is not None
        per = "; ".join(f"{p['name']} {p['median_C']:.4f}/{p['worst_C']:.4f}" for p in f.per_trajectory)
        print(f"  {label}: mean {f.median_C:.4f} °C median, {f.worst_C:.4f} worst  [{per}]")


if __name__ == "__main__":
    main()
