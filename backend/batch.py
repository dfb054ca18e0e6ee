"""The batch simulator's entry (`run_batch`): many independent headless runs in one compiled pass.

Each member of a batch (`backend.batch_members.Member`) is a whole headless run
(`backend.headless.run`): its own rig (plant variations), what its controller
believes of the rig, its controllers and gains, its trajectories, its seed, its
period, with or without the preheat. `backend.batch_state` packs them into flat
arrays and draws their noise, `backend.batch_results` builds their results and
this module runs them, on one thread or several; a compiled loop
(`backend.batch_loop`, numba) runs every member's periods and ticks: the program
(`control.program.RunProgram`), the controllers (`control.batch`, the same
arithmetic as `paper_step` / `model_step`), the plant (`sim.batch`, the same
as `sim.rig.advance`) and the paper's figures (`backend.metrics`)
accumulated row by row, so that memory stays one state per run; per-tick
tables only when asked for.

A batch of one gives the headless run's per-tick table and figures to
rounding (tests/unit/test_batch.py pins 1e-9): the noise is the same stream
(`numpy.random.default_rng(seed)`, one normal per RTD conversion and wire),
drawn in chunks of periods between calls of the compiled loop.

Pure: no clock, no I/O; time is the tick count.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

from smalab.backend import batch_slots as slots
from smalab.backend.batch_members import Member, MemberResult
from smalab.backend.batch_results import member_result
from smalab.backend.batch_state import PackedBatch

GROUPS_PER_THREAD = 8  # run_batch's work split: more groups than threads balance their load


def run_batch(
    members: Sequence[Member], *, tables: bool = False, chunk_periods: int = 100, threads: int = 1
) -> list[MemberResult]:
    """Run every member to its end; results in the members' order.

    tables: also build each member's per-tick RunTable (memory per tick).
    chunk_periods: PWM periods of noise drawn per member between compiled calls.
    threads: members run on this many threads (the compiled loop releases the GIL), in groups
    of about B / (8 threads) that each thread takes as it finishes one, so that a thread slowed
    by other work on its core, or given the longer members, does not hold up the others.
    """
    if not members:
        return []
    if chunk_periods < 1 or threads < 1:
        raise ValueError("chunk_periods and threads must be >= 1")
    batch = PackedBatch(members, tables, chunk_periods)
    n_groups = min(batch.B, threads * GROUPS_PER_THREAD) if threads > 1 else 1
    groups = np.array_split(np.arange(batch.B, dtype=np.int64), n_groups)

    def drive(group: NDArray[np.int64]) -> None:
        running = group
        while len(running):
            batch.step(running)
            running = running[batch.mi[running, slots.I_STATUS] == slots.STATUS_RUNNING]

    if threads == 1:
        drive(groups[0])
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(drive, groups))
    return [member_result(batch, b) for b in range(batch.B)]
