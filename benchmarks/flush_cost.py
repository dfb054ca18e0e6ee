"""What one SWMR flush of a run file costs, per pump batch.

    python -m benchmarks.flush_cost [--seconds 60] [--wires 1] [--speed 1] [--rate-hz 500]
                                    [--flush-every 1]

Records `--seconds` of run time into a new run file the way the recorder does,
one pump batch at a time (PUMP_S = 20 ms of wall time, so rate_hz * speed * 0.02
rows a batch): `RunWriter.append` (the rows into the tail journal: one os.write),
and every `--flush-every` batches the free-space check the recorder makes
(`space.shortage`) and `RunWriter.flush` (the writer's own free-space check, the
datasets' resize and write, h5py's SWMR flush, the journal's truncation).
`--flush-every 1` is a flush per batch; 25 is the recorder's FLUSH_S (0.5 s).
Prints the CPU time (this process's, user + system) and the wall time per batch
(p50, p99, max), and the share of one core at 50 batches a second.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from smalab.backend.instrument.pump import PUMP_S
from smalab.backend.loop.ring import row_dtype
from smalab.backend.storage.runfile import RunWriter
from smalab.backend.storage.space import shortage


def measure(
    folder: Path, seconds: float, wires: int, speed: float, rate_hz: float, flush_every: int = 1
) -> dict[str, float]:
    per_batch = max(1, round(rate_hz * speed * PUMP_S))
    batches = max(1, round(seconds * rate_hz / per_batch))
    dtype = row_dtype(wires)
    attrs = {"run_id": 1, "trajectory": {"kind": "steps"}, "controller": "paper", "created": 0.0}
    writer = RunWriter(folder / "run-000001.h5", wires, attrs, 0, 1.0 / rate_hz, min_free_mb=64.0)
    cpu: list[float] = []
    wall: list[float] = []
    tick = 0
    for i in range(batches):
        rows = np.zeros(per_batch, dtype=dtype)
        rows["tick"] = np.arange(tick, tick + per_batch)
        rows["run_id"] = 1
        rows["T_meas_C"] = 30.0 + np.random.default_rng(tick).normal(size=(per_batch, wires))
        tick += per_batch
        c0, w0 = time.process_time(), time.perf_counter()
        writer.append(rows)
        if (i + 1) % flush_every == 0:
            shortage(folder, 64.0)
            writer.flush()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    writer.close({"state": "complete", "reason": ""})
    c, w = np.array(cpu) * 1e3, np.array(wall) * 1e3
    return {
        "rows_per_batch": per_batch,
        "batches": batches,
        "cpu_ms_mean": float(c.mean()),
        "wall_ms_p50": float(np.percentile(w, 50)),
        "wall_ms_p99": float(np.percentile(w, 99)),
        "wall_ms_max": float(w.max()),
        "core_share_at_50_per_s": float(c.mean() / 1e3 / PUMP_S),
        "file_mb": (folder / "run-000001.h5").stat().st_size / 1e6,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="run time to record, s")
    ap.add_argument("--wires", type=int, default=1)
    ap.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    ap.add_argument("--rate-hz", type=float, default=500.0)
    ap.add_argument("--flush-every", type=int, default=1, help="batches between two flushes")
    ap.add_argument("--dir", type=Path, default=None, help="where to write (default: a temporary folder)")
    args = ap.parse_args()
    print(describe(), "| load", os.getloadavg())
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        got = measure(Path(tmp), args.seconds, args.wires, args.speed, args.rate_hz, args.flush_every)
    print(
        f"{args.wires} wire(s), speed {args.speed:g}, {got['rows_per_batch']:.0f} rows a batch, "
        f"a flush every {args.flush_every} batch(es), "
        f"{got['batches']:.0f} batches ({got['file_mb']:.1f} MB file): "
        f"CPU {got['cpu_ms_mean']:.3f} ms a batch = {100 * got['core_share_at_50_per_s']:.1f} % of a core "
        f"at 50 batches/s; wall p50 {got['wall_ms_p50']:.3f} ms, p99 {got['wall_ms_p99']:.3f} ms, "
        f"max {got['wall_ms_max']:.1f} ms"
    )


if __name__ == "__main__":
    main()
