"""numba's jit for the batch simulator's kernel, with a disk cache that knows the kernel is several files.

numba stamps a function's cached machine code with its own file only, yet
the kernel's outer functions (backend/batch_loop.py) have the functions
they call from other files compiled into them (a wire's ticks in
backend/batch_wire.py, the controllers in backend/control/batch.py, the
plant in sim/batch.py, the wire's hysteresis in sim/hysteresis_jit.py, the
slot numbers in backend/batch_slots.py): an edit to one of those left the
callers' cached code running the old version until the cache was deleted
(seen: a deliberately broken batch_wire.py still passed
tests/unit/test_batch.py from the cache). Here every kernel
function's cache entry is stamped with the content of all of the kernel's
files, so an edit to any of them recompiles the lot (about 10 s, once).

Where numba's caching internals are not as expected (another numba
version), the kernel compiles per process instead (correct, slower start).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numba

# The kernel's files, relative to the package root (the folder holding sim/ and backend/).
KERNEL_FILES = (
    "sim/kernel_jit.py",
    "sim/batch.py",
    "sim/hysteresis_jit.py",
    "backend/control/batch.py",
    "backend/batch_slots.py",
    "backend/batch_loop.py",
    "backend/batch_wire.py",
)
_ROOT = Path(__file__).resolve().parents[1]


def kernel_stamp(root: Path = _ROOT) -> str:
    """A hash of every kernel file's content (a missing file counts as missing)."""
    digest = hashlib.sha256()
    for rel in KERNEL_FILES:
        path = root / rel
        digest.update(rel.encode())
        digest.update(path.read_bytes() if path.is_file() else b"\0missing\0")
    return digest.hexdigest()


def _cache_class() -> Any:
    """numba's FunctionCache with locators that stamp entries with kernel_stamp(); None when
    numba's caching module does not have the parts this needs."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - another numba
        return None
    needed = ("FunctionCache", "CompileResultCacheImpl", "InTreeCacheLocator", "UserWideCacheLocator")
    if not all(hasattr(caching, name) for name in needed):  # pragma: no cover - another numba
        return None
    stamp = kernel_stamp()

    class InTree(caching.InTreeCacheLocator):
        def get_source_stamp(self) -> str:
            return stamp

    class UserWide(caching.UserWideCacheLocator):
        def get_source_stamp(self) -> str:
            return stamp

    class Impl(caching.CompileResultCacheImpl):
        _locator_classes = [InTree, UserWide]

    class KernelCache(caching.FunctionCache):
        _impl_class = Impl

    return KernelCache


_KERNEL_CACHE = _cache_class()


def kernel_jit(fn: Any) -> Any:
    """numba.njit(nogil, numpy's error model) with the kernel's cache (see the module's doc)."""
    dispatcher = numba.njit(nogil=True, error_model="numpy")(fn)
    if _KERNEL_CACHE is not None and hasattr(dispatcher, "_cache"):
        try:
            dispatcher._cache = _KERNEL_CACHE(dispatcher.py_func)
        except RuntimeError:  # no writable place for a cache: compile per process
            pass
    return dispatcher
