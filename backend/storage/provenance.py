"""Where a run came from: the software versions that recorded it, and its start time as text.

Every run file and run record carries `versions` (smalab, numpy, scipy, h5py, the HDF5
library, Python, and the git commit when smalab runs from a checkout: a citation can
then name the exact code). Finding the commit never fails a run: without git, or
outside a checkout, `git_commit` is None.
"""

from __future__ import annotations

import datetime as dt
import functools
import platform
import subprocess
from pathlib import Path
from typing import Any

GIT_TIMEOUT_S = 5.0


@functools.cache
def versions() -> dict[str, Any]:
    """The versions of what records a run (computed once per process)."""
    import h5py
    import numpy
    import scipy

    from smalab.backend import __version__

    commit, dirty = git_state(Path(__file__).resolve().parents[2])
    return {
        "smalab": __version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "h5py": h5py.__version__,
        "hdf5": h5py.version.hdf5_version,
        "python": platform.python_version(),
        "git_commit": commit,
        "git_dirty": dirty,
    }


def git_state(folder: Path) -> tuple[str | None, bool | None]:
    """(commit, has uncommitted changes) of the checkout holding `folder`; (None, None)
    when it is not in one or git is missing or slow."""
    if not (folder / ".git").exists():
        return None, None
    try:
        head = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False,
        )  # fmt: skip
        if head.returncode != 0:
            return None, None
        status = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None, None
    dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    return head.stdout.strip() or None, dirty


def iso_time(epoch_s: float) -> str:
    """An epoch time as ISO-8601 with the machine's UTC offset, to the millisecond
    (e.g. 2026-12-15T11:05:03.123+00:00)."""
    return dt.datetime.fromtimestamp(epoch_s).astimezone().isoformat(timespec="milliseconds")
