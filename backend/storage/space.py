"""Free space on the storage folder's file system."""

from __future__ import annotations

import shutil
from pathlib import Path

from smalab.backend.storage.errors import StorageFull

MB = 1_000_000  # Settings.storage_min_free_mb is in MB of 10^6 bytes


def free_bytes(path: Path) -> int:
    """Bytes free for this process on the file system holding `path` (its nearest existing parent)."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def shortage(path: Path, min_free_mb: float, need_bytes: int = 0) -> str | None:
    """Why `need_bytes` more would leave less than `min_free_mb` free on `path`'s file system
    (None: there is room). One line with both figures."""
    free = free_bytes(path)
    if free - need_bytes >= min_free_mb * MB:
        return None
    return (
        f"storage nearly full: {free / MB:.1f} MB free on {path}"
        + (f" ({need_bytes / MB:.1f} MB to write)" if need_bytes else "")
        + f", below the {min_free_mb:g} MB margin"
    )


def check_free(path: Path, min_free_mb: float, need_bytes: int = 0) -> None:
    """Raise StorageFull when writing `need_bytes` would leave less than the margin."""
    why = shortage(path, min_free_mb, need_bytes)
    if why is not None:
        raise StorageFull(why)
