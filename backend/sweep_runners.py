"""Where a batch runs: in this process, or on a Dask distributed cluster.

Tuning and sweeps hand their members to a runner; both runners give the
same results for the same members (each member carries its own seed), so
a study run on a cluster equals the local one. `runner_for` picks one from
`--scheduler tcp://HOST:8786` or `SMALAB_DASK_SCHEDULER`.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from typing import Any, Protocol

from smalab.backend.batch import run_batch
from smalab.backend.batch_members import Member, MemberResult

SCHEDULER_ENV = "SMALAB_DASK_SCHEDULER"
CONNECT_TIMEOUT_S = 10.0  # Dask's connect timeout; the handshake gets 5 s more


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
    got: dict[str, Any] = {}

    def connect() -> None:
        try:
            got["client"] = Client(address, timeout=CONNECT_TIMEOUT_S)  # type: ignore[no-untyped-call]
        except Exception as exc:  # said below, in the caller's thread
            got["error"] = exc

    # Client's own timeout covers the TCP connect only: a port that accepts and never
    # speaks Dask (a web server) kept it waiting for the handshake for good.
    thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + 5.0)
    if "client" in got:
        return DaskRunner(got["client"]), got["client"]
    if "error" in got:
        raise ValueError(f"cannot reach the Dask scheduler at {address}: {got['error']}")
    raise ValueError(
        f"no Dask scheduler answered at {address} within {CONNECT_TIMEOUT_S + 5.0:g} s "
        "(something listens there, but it does not speak Dask)"
    )
