"""SMA Lab, installed as one import namespace.

The repository keeps its three code folders at the top (`backend/`, `sim/`,
`hardware/`); the package maps them to `smalab.backend`, `smalab.sim` and
`smalab.hardware` (`[tool.setuptools.package-dir]` in pyproject.toml), so
`smalab` is the only name an install adds to a user's environment.

For scripts: `smalab.load_run(path_or_url)` reads a run as an xarray Dataset;
`smalab.client.Lab(url)` drives a running instrument.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from smalab.backend import __version__

if TYPE_CHECKING:
    from smalab.load import load_run

__all__ = ["__version__", "load_run"]


def __getattr__(name: str) -> Any:
    """`load_run` imported on first use: `import smalab` stays light (no xarray) for the server."""
    if name == "load_run":
        from smalab.load import load_run

        return load_run
    raise AttributeError(f"module 'smalab' has no attribute {name!r}")
