"""The batch simulator's speed, in multiples of real time (simulated s per wall s).

    python -m benchmarks.batch_speed [--repeats 7] [--batch 1000] [--batch-repeats 3] [--threads 2]

One run of the 300 s step sequence (the paper's controller, one wire) several
times, median and spread, against `backend.headless` on the same run; then a
batch of N such runs (seeds 0..N-1) on 1 and on `--threads` threads, several
times, the aggregate ratio (N x 300 s over the wall time), median and spread.
Also the process CPU time (simulated s per CPU s, and ns per run-tick), so that
a figure taken on a loaded machine can be read against an idle one. The load
average before and after each part is printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

from benchmarks.machine import describe
from smalab.backend.batch import run_batch
from smalab.backend.batch_members import Member
from smalab.backend.headless import RunSetup, run
from smalab.backend.trajectories import parse_json, sample

STEPS = Path(__file__).resolve().parents[1] / "examples" / "steps_paper.json"


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--batch-repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    setup = RunSetup()
    ref = sample(parse_json(json.loads(STEPS.read_text())), setup.limits())
    run_batch([Member((ref,), setup)])  # compile (or load the cache)
    run([ref], setup)

    print(f"one 300 s run, {args.repeats} repeats ({load()}):")
    for label, fn in (
        ("batch simulator", lambda s: run_batch([Member((ref,), s)], chunk_periods=2000)),
        ("headless", lambda s: run([ref], s)),
    ):
        wall, cpu = [], []
        for seed in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            fn(replace(setup, seed=seed))
            wall.append(ref.duration_s / (time.perf_counter() - t0))
            cpu.append(ref.duration_s / (time.process_time() - c0))
        wall.sort()
        print(
            f"  {label:15s} median {statistics.median(wall):7.0f}x real time (min {wall[0]:.0f}x, "
            f"max {wall[-1]:.0f}x); per CPU second {statistics.median(cpu):.0f}x"
        )
    members = [Member((ref,), replace(setup, seed=seed)) for seed in range(args.batch)]
    run_ticks = args.batch * round(ref.duration_s / setup.rig.tick_s)
    for threads in sorted({1, args.threads}):
        before = load()
        wall, cpu = [], []
        for _ in range(args.batch_repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            results = run_batch(members, threads=threads, chunk_periods=500)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            assert all(r.error is None for r in results)
        sim_s = args.batch * ref.duration_s
        ratios = sorted(sim_s / w for w in wall)
        cpu_s = statistics.median(cpu)
        print(
            f"batch of {args.batch} on {threads} thread{'s' if threads > 1 else ''}, "
            f"{args.batch_repeats} repeats: median {statistics.median(ratios):.0f}x aggregate real time "
            f"(min {ratios[0]:.0f}x, max {ratios[-1]:.0f}x; {statistics.median(wall):.2f} s wall); "
            f"per CPU second {sim_s / cpu_s:.0f}x ({cpu_s / run_ticks * 1e9:.1f} ns per run-tick); "
            f"{before}, after: {load()}"
        )


if __name__ == "__main__":
    main()
