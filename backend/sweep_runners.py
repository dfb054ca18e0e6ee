"""Where a batch runs: in this process, or on a Dask distributed cluster.

Tuning and sweeps hand their members to a runner; both runners give the
same results for the same members (each member carries its own seed), so
a study run on a cluster equals the local one. `runner_for` picks one from
`--scheduler tcp://HOST:8786` or `SMALAB_DASK_SCHEDULER`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Protocol

from smalab.backend.batch import Member, MemberResult, run_batch

SCHEDULER_ENV = "SMALAB_DASK_SCHEDULER"


class Runner(Protocol):
    def run(self, members: Sequence[Member], *, tables: bool = False) -> list[MemberResult]: ...

    def describe(self) -> str: ...


class LocalRunner:
    """The batch simulator in this process, over `threads` threads."""

    def __init__(self, threads: int = 1) -> None:
        self.threads = max(1, threads)

    def run(self, members: Sequence[Member], *, tables: bool = False) -> list[MemberResult]:
        return run_batch(members, tables=tables, threads=self.threads)

    def describe(self) -> str:
        return f"local, {self.threads} thread{'s' if self.threads > 1 else ''}"


def _run_chunk(members: list[Member], tables: bool) -> list[MemberResult]:
    return run_batch(members, tables=tables)


class DaskRunner:
    """The batch split into chunks of `chunk` members, one Dask task each."""

    def __init__(self, client: Any, chunk: int = 64) -> None:
        self.client = client
        self.chunk = max(1, chunk)

    def run(self, members: Sequence[Member], *, tables: bool = False) -> list[MemberResult]:
        parts = [list(members[i : i + self.chunk]) for i in range(0, len(members), self.chunk)]
        futures = self.client.map(_run_chunk, parts, tables=tables, pure=False)
        out: list[MemberResult] = []
        for part in self.client.gather(futures):
            out.extend(part)
        return out

    def describe(self) -> str:
        return f"dask, scheduler {self.client.scheduler.address}"


def runner_for(scheduler: str | None, threads: int = 1) -> tuple[Runner, Any]:
    """(runner, client or None): a Dask runner when a scheduler is given (or in the
    environment), else local. The caller closes the client."""
    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if not address:
        return LocalRunner(threads), None
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a dependency of the project
        raise ValueError(f"--scheduler needs dask distributed: {exc}") from None
    try:
        client = Client(address, timeout=10)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    return DaskRunner(client), client
