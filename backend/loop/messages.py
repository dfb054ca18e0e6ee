"""What crosses between the backend and the loop process (pickled).

Commands go in through a pipe and apply at the next tick boundary (gains at
the next PWM period); events come out through the event channel, each stamped
with the loop tick it happened at. One frozen dataclass per event kind: the
backend dispatches them with `match` (and `assert_never`), so a kind nobody
handles is a type error, not a traceback.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

from smalab.backend.control.controllers import ControllerName, PlantKnowledge, needs_plan
from smalab.backend.control.heating_plan import HeatingPlan
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import ProgramOptions, WireGains
from smalab.backend.loop.joint_guard import PairGuard
from smalab.backend.trajectories import Sampled

# --- commands -------------------------------------------------------------


@dataclass(frozen=True)
class StartRun:
    """One program per wire: refs[w] is wire w's trajectory (None: held off),
    controllers[w] its controller (empty: options.controller for every wire),
    wire_gains[w] its gains at the start (empty / None: paper_gains, model_gains)."""

    run_id: int
    refs: tuple[Sampled | None, ...]
    options: ProgramOptions
    paper_gains: PaperGains
    model_gains: ModelGains
    seed: int | None = None  # sim: start from a rig at rest with this seed
    plant: PlantKnowledge | None = None  # the calibration the controllers use (None: the rig's own)
    controllers: tuple[ControllerName, ...] = ()
    wire_gains: tuple[WireGains | None, ...] = ()
    # A rig's antagonistic pairs and their hand-over thresholds (backend/loop/joint_guard.py);
    # empty on a joint rig: the loop's own (each pair at its wire's M_f).
    pairs: tuple[PairGuard, ...] = ()
    # plans[w]: a `planned` wire's heating plan, made in the server before the start (the
    # loop never plans: a planned wire that needs one and has none is refused). Empty: none.
    plans: tuple[HeatingPlan | None, ...] = ()

    def unplanned(self) -> list[int]:
        """The `planned` wires that need a plan and came without one."""
        names = self.controllers or (self.options.controller,) * len(self.refs)
        plans = self.plans or (None,) * len(self.refs)
        return [
            w
            for w, (c, r, p) in enumerate(zip(names, self.refs, plans, strict=False))
            if r is not None and r.kind != "joint_plan" and needs_plan(c, r) and p is None
        ]


@dataclass(frozen=True)
class StopRun:
    run_id: int


@dataclass(frozen=True)
class EStop:
    source: str = "api"


@dataclass(frozen=True)
class Reset:
    pass


@dataclass(frozen=True)
class SetGains:
    """The gains in force for every wire (or only `wire`'s program, during a run) from
    the next PWM period on. request_id numbers the backend's accepted change (0: none),
    echoed in GainsApplied."""

    paper: PaperGains
    model: ModelGains
    request_id: int = 0
    wire: int | None = None  # None: every wire


@dataclass(frozen=True)
class Shutdown:
    pass


@dataclass(frozen=True)
class Stall:
    """Tests only (settings.allow_test_commands): block the loop this long."""

    ms: float


@dataclass(frozen=True)
class Trip:
    """The backend ends the run and latches every output off (e.g. storage nearly
    full); like EStop, reset clears it."""

    reason: str


Command = StartRun | StopRun | EStop | Reset | SetGains | Shutdown | Stall | Trip

# --- events ---------------------------------------------------------------


@dataclass(frozen=True)
class _Stamp:
    tick: int
    t_s: float  # rig time, s
    wall_s: float  # wall clock, s since the epoch
    kind: ClassVar[str]

    def record(self) -> dict[str, Any]:
        """As a JSON object in a run file's `events`: kind, tick, t_s, wall_s, then the fields."""
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class LoopReady(_Stamp):
    kind: ClassVar[str] = "loop_ready"
    rate_hz: float
    sim_speed: float
    tripped: str | None
    sched_fifo: bool
    mlock: bool


@dataclass(frozen=True)
class DriverOpen(_Stamp):
    kind: ClassVar[str] = "driver_open"
    driver: str


@dataclass(frozen=True)
class DriverFailed(_Stamp):
    kind: ClassVar[str] = "driver_failed"
    message: str


@dataclass(frozen=True)
class RunStarted(_Stamp):
    kind: ClassVar[str] = "run_started"
    run_id: int
    seed: int | None


@dataclass(frozen=True)
class PreheatDone(_Stamp):
    kind: ClassVar[str] = "preheat_done"
    run_id: int
    start_s: float | None


@dataclass(frozen=True)
class RunEnded(_Stamp):
    kind: ClassVar[str] = "run_ended"
    run_id: int
    state: str  # complete, stopped, tripped, incomplete
    reason: str | None


@dataclass(frozen=True)
class GainsApplied(_Stamp):
    """The gains in force from this tick on; request_ids: the backend's accepted
    changes this application carries (a later one supersedes earlier ones)."""

    kind: ClassVar[str] = "gains_applied"
    run_id: int | None
    paper: dict[str, float]
    model: dict[str, float]
    request_ids: tuple[int, ...] = ()
    wire: int | None = None  # None: every wire; else only this wire's program


@dataclass(frozen=True)
class Tripped(_Stamp):
    kind: ClassVar[str] = "tripped"
    run_id: int | None
    reason: str
    estop: bool


@dataclass(frozen=True)
class ResetDone(_Stamp):
    kind: ClassVar[str] = "reset"
    note: str | None = None  # "nothing to reset" when nothing was latched


@dataclass(frozen=True)
class Refused(_Stamp):
    kind: ClassVar[str] = "refused"
    run_id: int | None
    reason: str


@dataclass(frozen=True)
class Stats(_Stamp):
    """The loop's lateness so far (µs) and its tick counts."""

    kind: ClassVar[str] = "stats"
    lateness: dict[str, float] = field(default_factory=dict)
    events_dropped: int = 0  # events the loop could not hand on (its pipe full)
    gc_max_us: float = 0.0  # the longest garbage collection in the loop process, µs
    sim_speed_actual: float | None = None  # sim driver: the speed kept, x real time (None: real driver)
    sim_slowed_s: float = 0.0  # sim driver: wall time the simulated clock was slowed for, s


@dataclass(frozen=True)
class LoopError(_Stamp):
    kind: ClassVar[str] = "loop_error"
    traceback: str


Event = (
    LoopReady
    | DriverOpen
    | DriverFailed
    | RunStarted
    | PreheatDone
    | RunEnded
    | GainsApplied
    | Tripped
    | ResetDone
    | Refused
    | Stats
    | LoopError
)
EVENT_TYPES: tuple[type[_Stamp], ...] = (
    LoopReady, DriverOpen, DriverFailed, RunStarted, PreheatDone, RunEnded,
    GainsApplied, Tripped, ResetDone, Refused, Stats, LoopError,
)  # fmt: skip
