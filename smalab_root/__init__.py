"""SMA Lab, installed as one import namespace.

The repository keeps its three code folders at the top (`backend/`, `sim/`,
`hardware/`); the package maps them to `smalab.backend`, `smalab.sim` and
`smalab.hardware` (`[tool.setuptools.package-dir]` in pyproject.toml), so
`smalab` is the only name an install adds to a user's environment.
"""

from smalab.backend import __version__

__all__ = ["__version__"]
