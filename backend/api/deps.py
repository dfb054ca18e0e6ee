"""FastAPI dependencies shared by the routers: the lifespan's state and who may change things."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from smalab.backend.api.state import Lab
from smalab.backend.errors import NotFound, Unavailable
from smalab.backend.instrument import Instrument
from smalab.backend.storage.index_rows import RunRow, TrajectoryRow


def lab(conn: HTTPConnection) -> Lab:
    """The lifespan's state (a request or a WebSocket)."""
    found = getattr(conn.app.state, "lab", None)
    if not isinstance(found, Lab):
        raise Unavailable("the instrument is not started")
    return found


def instrument(conn: HTTPConnection) -> Instrument:
    return lab(conn).instrument


def may_change(conn: HTTPConnection) -> None:
    """A change: the bearer token (beyond loopback) and the operator lease."""
    access = lab(conn).access
    access.check_token(conn)
    access.check_lease(conn)


def may_compute(conn: HTTPConnection) -> None:
    """A request that holds the server's one planner (a joint plan): the bearer token, not the
    lease (anyone with the token may preview a plan while another client drives the rig)."""
    lab(conn).access.check_token(conn)


LabDep = Annotated[Lab, Depends(lab)]
InstrumentDep = Annotated[Instrument, Depends(instrument)]


def run_row(inst: Instrument, rid: int) -> RunRow:
    """The run `rid`, or 404."""
    run = inst.index.run(rid)
    if run is None:
        raise NotFound(f"no run {rid}")
    return run


def trajectory_row(inst: Instrument, tid: int) -> TrajectoryRow:
    """The trajectory `tid`, or 404."""
    row = inst.index.trajectory(tid)
    if row is None:
        raise NotFound(f"no trajectory {tid}")
    return row
