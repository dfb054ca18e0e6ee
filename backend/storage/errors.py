"""Storage faults, raised by the storage layer instead of bare h5py/sqlite/OS errors,
so a recorder can end a run cleanly (outputs off, the file kept) and the API can name
the file."""

from __future__ import annotations

from pathlib import Path


class StorageError(Exception):
    """Writing or reading run storage failed; the message names the file and why."""


class StorageFull(StorageError):
    """Free space is below the margin (or the disk is full): recording must stop."""


class CorruptRunFile(StorageError):
    """A run file that cannot be read: truncated, damaged, or not a run file."""

    def __init__(self, path: Path, why: str) -> None:
        super().__init__(f"run file {path} cannot be read: {why}")
        self.path = path
        self.why = why
