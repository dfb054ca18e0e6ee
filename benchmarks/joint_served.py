"""Joint runs through a served rig: `smalab serve --rig rigs/sim-cannula.toml` over real HTTP.

    python -m benchmarks.joint_served [--speed 20] [--gains-ki 0.25]

The loop process, the sim driver's joints (hardware/sim_driver.py), the
loop's switch guard (backend/loop/joint_guard.py) and each wire's controller
per heating segment (backend/control/segmented.py): per joint the run's own
figures (`metrics[w].joint`: RMS angle error once the plan's preheat is over,
switches used against the planner's minimum, energy of the pair, hottest
reading) and the wall time, for the two-joint trajectory of
tests/api/test_joint_runs_api.py and the reversal (stretched) with the
paper's rule and the early switch (below 36 °C). The model controller's
integral is off (ki 0) by default, as the headless check's choice
(docs/joints.md); --gains-ki sets it.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.machine import describe
from tests.api.test_joint_runs_api import REVERSAL, RIG, TWO_JOINTS
from tests.server import Server

CASES: list[tuple[str, dict[str, Any]]] = [
    ("two joints: 0→10° in 20 s, then 0→−5° 40–70 s", {"trajectory": TWO_JOINTS}),
    ("reversal 15° then −5° after 15 s (stretched), paper", {"trajectory": REVERSAL, "stretch": True}),
    ("reversal (stretched), early switch below 36 °C",
     {"trajectory": REVERSAL, "stretch": True, "rule": "early", "early_C": 36.0}),
]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--gains-ki", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(describe())
    print("| trajectory | joint | RMS angle error, deg | switches used / planned | energy, J | execution, s "
          "| hottest reading, °C | wall, s |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    with (
        tempfile.TemporaryDirectory() as d,
        Server(Path(d), speed=args.speed, args=("--rig", str(RIG))) as srv,
    ):
        for label, joints in CASES:
            body = {"joints": joints, "controller": "model", "seed": args.seed,
                    "gains": {"model": {"ki_per_s": args.gains_ki}}}  # fmt: skip
            t0 = time.monotonic()
            r = srv.http.post("/api/runs", json=body)
            r.raise_for_status()
            done = srv.wait_run(r.json()["id"], 1800.0)
            wall = time.monotonic() - t0
            assert done["state"] == "complete", done
            plan = done["joint_run"]["plan"]
            seen: set[int] = set()
            for m in done["metrics"]:
                f = m.get("joint")
                if f is None or f["joint"] in seen:
                    continue
                seen.add(f["joint"])
                p = next((j for j in plan["joints"] if j["joint"] == f["joint"]), None)
                if p is None:  # a joint the trajectory does not move: its wires held off
                    continue
                rms, used, planned = f["rms_angle_error_deg"], f["switches_used"], f["switches_planned"]
                print(f"| {label} | {f['name']} | {rms:.2f} | {used} / {planned} | {f['energy_J']:.1f} "
                      f"| {p['execution_s']:.1f} | {f['peak_C']:.1f} | {wall:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
