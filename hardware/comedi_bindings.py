"""Finding comedi's Python bindings (Debian's `python3-comedilib`) at run time.

Imported only when a comedi driver opens its card, so that the driver modules import
anywhere (the bindings are a system package, outside the venv).
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def import_comedi() -> ModuleType:
    """Debian's bindings: the SWIG module `comedi/comedi.py` (no package `__init__`, so it is
    `comedi.comedi`); an upstream build installs a top-level `comedi`. Tries the venv's path
    first, then once more with Debian's dist-packages appended."""

    def attempt() -> ModuleType | None:
        for name in ("comedi.comedi", "comedi"):
            try:
                mod = importlib.import_module(name)
            except ImportError:
                continue
            if hasattr(mod, "comedi_open"):
                return mod
        return None

    mod = attempt()
    if mod is None and DIST_PACKAGES not in sys.path:
        sys.path.append(DIST_PACKAGES)
        importlib.invalidate_caches()
        mod = attempt()
    if mod is None:
        raise RuntimeError(
            "the comedi Python bindings are not importable: install them with "
            "`sudo apt-get install python3-comedilib` and run the instrument's venv with access to "
            f"Debian's dist-packages ({DIST_PACKAGES}; e.g. create the venv with "
            "--system-site-packages), with the same Python version as the system's python3"
        )
    return mod
