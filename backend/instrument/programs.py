"""A run's per-wire programs, as asked, as stored and as run.

A run holds one program per wire: its trajectory (by id, or an inline plan
such as a calibration's, or none: held off), its controller and its gains.
The shorthand (one trajectory for every wire) is the list with that
trajectory on each wire. The index and the run's file keep each wire's own
copy of its trajectory, so a run never depends on the trajectory table later.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, cast

from smalab.backend.control.controllers import CONTROLLERS, ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import PLANNED, WireGains
from smalab.backend.errors import Conflict, Invalid, NotFound
from smalab.backend.instrument.joint_runs import references as joint_references
from smalab.backend.storage.index_rows import RunRow, TrajectoryRow
from smalab.backend.trajectories import RigLimits, Sampled, TrajectoryError, parse_json, sample


@dataclass(frozen=True)
class WireProgram:
    """What one wire does in a run. trajectory_id None and no plan: held off."""

    wire: int
    trajectory_id: int | None
    controller: ControllerName = "paper"
    gains: WireGains | None = None  # None: the run's gains
    plan: dict[str, Any] | None = None  # an inline trajectory spec (a calibration plan)


def shorthand(trajectory_id: int, controller: ControllerName, n_wires: int) -> list[WireProgram]:
    """One trajectory and controller for every wire (today's POST /api/runs body)."""
    return [WireProgram(w, trajectory_id, controller) for w in range(n_wires)]


def resolve(
    programs: Sequence[WireProgram],
    n_wires: int,
    trajectory: Callable[[int], TrajectoryRow | None],
    sampled: Callable[[TrajectoryRow], Sampled],
    limits: RigLimits,
) -> tuple[list[dict[str, Any]], list[Sampled | None]]:
    """Checked programs for every wire (missing wires held off) as stored, and their references.
    Raises Invalid / NotFound, changing nothing."""
    by_wire: dict[int, WireProgram] = {}
    for p in programs:
        if not 0 <= p.wire < n_wires:
            raise Invalid(f"wire {p.wire}: this rig has wires 0-{n_wires - 1}")
        if p.wire in by_wire:
            raise Invalid(f"wire {p.wire} is given twice")
        if p.controller not in CONTROLLERS:
            raise Invalid(f"wire {p.wire}: unknown controller {p.controller!r}")
        by_wire[p.wire] = p
    stored: list[dict[str, Any]] = []
    refs: list[Sampled | None] = []
    for w in range(n_wires):
        p = by_wire.get(w, WireProgram(w, None))
        spec: dict[str, Any] | None = None
        ref: Sampled | None = None
        if p.trajectory_id is not None:
            row = trajectory(p.trajectory_id)
            if row is None:
                raise NotFound(f"no trajectory {p.trajectory_id}")
            try:
                ref = sampled(row)
            except TrajectoryError as exc:  # the rig's limits changed since the upload
                raise Invalid(f"trajectory {p.trajectory_id} no longer fits this rig: {exc}") from None
            spec = row.spec
        elif p.plan is not None:
            try:
                ref = sample(parse_json(p.plan), limits)
            except TrajectoryError as exc:
                raise Invalid(f"wire {w}: {exc}") from None
            spec = p.plan
        stored.append(
            {
                "wire": w,
                "trajectory_id": p.trajectory_id,
                "trajectory": spec,
                "controller": p.controller if spec is not None else "off",
                "kind": ref.kind if ref is not None else "off",
                "duration_s": ref.duration_s if ref is not None else 0.0,
                "gains": asdict(p.gains) if p.gains is not None else None,
            }
        )
        refs.append(ref)
    if all(r is None for r in refs):
        raise Invalid("every wire is held off: give at least one wire a trajectory")
    return stored, refs


def stored_programs(run: RunRow, n_wires: int) -> list[dict[str, Any]]:
    """A run's stored programs; a run from before per-wire programs: its one trajectory on every wire."""
    if run.wires:
        return run.wires
    return [
        {"wire": w, "trajectory_id": run.trajectory_id, "trajectory": None, "controller": run.controller,
         "kind": None, "duration_s": run.duration_s, "gains": None}
        for w in range(n_wires)
    ]  # fmt: skip


def wire_gains(stored: Sequence[dict[str, Any]]) -> tuple[WireGains | None, ...]:
    out: list[WireGains | None] = []
    for p in stored:
        g = p.get("gains")
        out.append(WireGains(PaperGains(**g["paper"]), ModelGains(**g["model"])) if g else None)
    return tuple(out)


def controllers(stored: Sequence[dict[str, Any]]) -> tuple[ControllerName, ...]:
    """Each wire's controller (a held-off wire's is moot: "paper")."""
    return tuple(cast(ControllerName, p["controller"]) if p["controller"] in CONTROLLERS else "paper"
                 for p in stored)  # fmt: skip


def refs_from_attrs(
    attrs: dict[str, Any], n_wires: int, limits: RigLimits, decode: Callable[[Any], Any]
) -> tuple[Sampled | None, ...]:
    """The references a run file carries: each wire's own copy (`programs`), or one
    `trajectory` for every wire (files from before per-wire programs)."""
    if "programs" in attrs:
        progs = decode(attrs["programs"])
        return tuple(
            joint_references([p])[0]
            if p.get("kind") == PLANNED  # a joint run's planned program (joint_runs.py)
            else sample(parse_json(p["trajectory"]), limits)
            if p.get("trajectory") is not None
            else None
            for p in progs
        )
    return (sample(parse_json(decode(attrs["trajectory"])), limits),) * n_wires


def check_wire_change(run: RunRow | None, wire: int, n_wires: int) -> None:
    """A gain change for one wire's program: the wire exists and runs a program in the running
    run (`run`, None when there is none). Raises Invalid / Conflict."""
    if not 0 <= wire < n_wires:
        raise Invalid(f"wire {wire}: this rig has wires 0-{n_wires - 1}")
    if run is None:
        raise Conflict("no run is going: a change for one wire applies to its program in a run")
    if stored_programs(run, n_wires)[wire]["controller"] == "off":
        raise Invalid(f"wire {wire} is held off in run {run.id}: it has no controller to change")
