"""A single-writer shared-memory ring of per-tick telemetry rows.

The loop writes a row per tick and then bumps a 64-bit counter; readers copy
whatever is new since their last position, never taking a lock or making the
writer wait. A reader that falls more than the ring's capacity behind loses
the oldest rows and is told how many.
"""

from __future__ import annotations

from multiprocessing import shared_memory

import numpy as np
from numpy.typing import NDArray

HEADER_BYTES = 64  # the counter, padded to a cache line

# Row flags
RUNNING = 1
TRIPPED = 2
PREHEATING = 4


def row_dtype(n_wires: int, n_joints: int = 0) -> np.dtype[np.void]:
    """One tick's row; a rig with joints adds `joint_counts` (each joint's angle sensor)."""
    w = (n_wires,)
    joints = [("joint_counts", "<i8", (n_joints,))] if n_joints else []
    return np.dtype(
        [
            ("tick", "<u8"),  # loop ticks since the loop started
            ("t_s", "<f8"),  # loop (rig) time, s
            ("wall_s", "<f8"),  # wall clock at the tick, s since the epoch
            ("run_id", "<i8"),  # 0 when no run
            ("t_traj_s", "<f8"),  # the trajectory's clock, s (NaN with no run)
            ("flags", "u1"),
            ("lateness_us", "<f4"),
            ("T_meas_C", "<f8", w),
            ("T_true_C", "<f8", w),
            ("T_ref_C", "<f8", w),
            ("width_ms", "<f4", w),
            ("switch", "u1", w),
            ("encoder_counts", "<i8", w),
            *joints,
        ]
    )


class TelemetryRing:
    def __init__(
        self, shm: shared_memory.SharedMemory, n_wires: int, capacity: int, owner: bool, n_joints: int = 0
    ) -> None:
        self._shm = shm
        self.n_wires = n_wires
        self.n_joints = n_joints
        self.capacity = capacity
        self.dtype = row_dtype(n_wires, n_joints)
        self._owner = owner
        buf = shm.buf
        assert buf is not None
        self._counter: NDArray[np.uint64] = np.ndarray((1,), dtype="<u8", buffer=buf, offset=0)
        self.rows: NDArray[np.void] = np.ndarray(
            (capacity,), dtype=self.dtype, buffer=buf, offset=HEADER_BYTES
        )

    @classmethod
    def create(cls, n_wires: int, capacity: int = 1 << 16, n_joints: int = 0) -> TelemetryRing:
        size = HEADER_BYTES + capacity * row_dtype(n_wires, n_joints).itemsize
        shm = shared_memory.SharedMemory(create=True, size=size)
        ring = cls(shm, n_wires, capacity, owner=True, n_joints=n_joints)
        ring._counter[0] = 0
        return ring

    @classmethod
    def attach(cls, name: str, n_wires: int, capacity: int, n_joints: int = 0) -> TelemetryRing:
        # The creating process owns the segment's lifetime (it unlinks it); on
        # 3.11 a spawned child shares the parent's resource tracker, so the
        # attach's registration is the same entry, removed by that unlink.
        shm = shared_memory.SharedMemory(name=name)
        return cls(shm, n_wires, capacity, owner=False, n_joints=n_joints)

    @property
    def name(self) -> str:
        return self._shm.name

    @property
    def written(self) -> int:
        return int(self._counter[0])

    def write(self, row: tuple[object, ...]) -> None:
        """Append one row (a tuple in the dtype's field order)."""
        n = int(self._counter[0])
        self.rows[n % self.capacity] = row
        self._counter[0] = n + 1

    def read_since(self, position: int) -> tuple[NDArray[np.void], int, int]:
        """Rows written since `position`: (rows, new position, rows lost)."""
        end = int(self._counter[0])
        start = max(position, end - self.capacity + 1)  # keep clear of the slot being written
        lost = start - position
        if end <= start:
            return self.rows[:0].copy(), end, max(lost, 0)
        idx = np.arange(start, end) % self.capacity
        out = self.rows[idx].copy()
        # Anything overwritten while we copied is dropped from the front.
        after = int(self._counter[0])
        overrun = after - self.capacity + 1 - start
        if overrun > 0:
            out = out[overrun:]
            lost += overrun
        return out, end, lost

    def close(self) -> None:
        del self._counter
        del self.rows
        self._shm.close()
        if self._owner:
            self._shm.unlink()
