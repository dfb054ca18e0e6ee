"""The WebSocket's messages, one model per kind (exported to frontend/schema/ws.schema.json
and generated into frontend/src/generated/ws.ts), and the message for each loop event."""

from __future__ import annotations

from typing import Annotated, Any, Literal, assert_never

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from smalab.backend.instrument.listeners import PlanningNote
from smalab.backend.loop import messages as m


class _Message(BaseModel):
    # Every field is always sent, so the generated TypeScript has none optional.
    model_config = ConfigDict(json_schema_serialization_defaults_required=True)


class TelemetryMessage(_Message):
    """Every tick's samples since the last batch. Per-wire fields are lists
    per wire, each as long as `tick`. NaN is sent as null."""

    type: Literal["telemetry"] = "telemetry"
    n_wires: int
    tick_s: float
    tick: list[int]
    t_s: list[float] = Field(description="rig time, s")
    wall_s: list[float] = Field(description="wall clock when sampled, s since the epoch")
    run_id: list[int]
    t_traj_s: list[float | None]
    lateness_us: list[float] = Field(description="how late the loop woke for this tick, µs")
    running: list[bool]
    preheating: list[bool]
    tripped: list[bool]
    T_meas_C: list[list[float | None]]
    T_true_C: list[list[float | None]]
    T_ref_C: list[list[float | None]]
    width_ms: list[list[float]]
    switch: list[list[int]]
    strain_model: list[list[float | None]]
    strain_measured: list[list[float | None]]
    stress_MPa: list[list[float | None]] = Field(
        description="force sensing: the wire's stress from the encoder strain and the temperature through "
        "the constitutive model; null where not sensed (outside the transformation, or no encoder)"
    )
    stress_sd_MPa: list[list[float | None]] = Field(
        description="its 1 sd: RTD noise, encoder quantisation and the calibration's parameter sds"
    )
    dropped: int = Field(0, description="batches this client lost since the last one it got")
    # A rig with joints ([[joint]]): per joint, each as long as `tick` (backend/api/telemetry_joints.py).
    joint_angle_deg: list[list[float | None]] | None = Field(
        None, description="each joint's measured angle, deg"
    )
    joint_angle_ref_deg: list[list[float | None]] | None = Field(
        None, description="each joint's reference angle in a joint run, deg (null: none)"
    )
    moment_Nmm: list[list[float | None]] | None = Field(
        None, description="each joint's external moment estimated once a period, N mm"
    )
    moment_u_Nmm: list[list[float | None]] | None = Field(None, description="its 1 sd, N mm")


class _Stamped(_Message):
    tick: int
    t_s: float = Field(description="rig time, s")
    wall_s: float = Field(description="wall clock, s since the epoch")


class RunStartedData(BaseModel):
    seed: int | None


class PreheatDoneData(BaseModel):
    start_s: float | None = Field(description="run time the trajectory's clock started, s")


class RunEndedData(BaseModel):
    state: Literal["complete", "stopped", "tripped", "incomplete"]
    reason: str | None


class GainsAppliedData(BaseModel):
    paper: dict[str, float]
    model: dict[str, float]
    request_ids: list[int] = Field(description="the accepted changes (PATCH /api/gains) this carries")
    wire: int | None = Field(description="null: every wire's gains; else only this wire's program")


class RefusedData(BaseModel):
    reason: str


class NoteData(BaseModel):
    text: str
    run_t_s: float = Field(description="its time from the run's start, s")


class RunStartedMessage(_Stamped):
    type: Literal["run_event"] = "run_event"
    kind: Literal["run_started"] = "run_started"
    run_id: int
    data: RunStartedData


class PreheatDoneMessage(_Stamped):
    type: Literal["run_event"] = "run_event"
    kind: Literal["preheat_done"] = "preheat_done"
    run_id: int
    data: PreheatDoneData


class RunEndedMessage(_Stamped):
    type: Literal["run_event"] = "run_event"
    kind: Literal["run_ended"] = "run_ended"
    run_id: int
    data: RunEndedData


class GainsAppliedMessage(_Stamped):
    type: Literal["run_event"] = "run_event"
    kind: Literal["gains_applied"] = "gains_applied"
    run_id: int | None
    data: GainsAppliedData


class RefusedMessage(_Stamped):
    type: Literal["run_event"] = "run_event"
    kind: Literal["refused"] = "refused"
    run_id: int | None
    data: RefusedData


class NoteMessage(_Stamped):
    """An operator's note added to a run (POST /api/runs/{id}/notes): tick and t_s are the
    time it is at, wall_s when it was written."""

    type: Literal["run_event"] = "run_event"
    kind: Literal["note"] = "note"
    run_id: int
    data: NoteData


def note_message(run_id: int, record: dict[str, Any]) -> NoteMessage:
    at = {"tick": record["tick"], "t_s": record["t_s"], "wall_s": record["wall_s"]}
    return NoteMessage(**at, run_id=run_id, data=NoteData(text=record["text"], run_t_s=record["run_t_s"]))


class PlanningData(BaseModel):
    phase: Literal["planning", "stopped"] = Field(
        description="planning: its heating plans are being made; stopped: given up (reason). Once made, "
        "run_started follows"
    )
    estimate_s: float | None = Field(description="planning: about how long it takes in all, s")
    reason: str | None


class PlanningMessage(_Message):
    """A run's `planned` wires' heating plans being made before it starts (no loop tick: the
    loop is not running it yet), or given up."""

    type: Literal["run_event"] = "run_event"
    kind: Literal["planning"] = "planning"
    run_id: int
    wall_s: float = Field(description="wall clock, s since the epoch")
    data: PlanningData


def planning_message(note: PlanningNote) -> PlanningMessage:
    data = PlanningData.model_validate(
        {"phase": note.phase, "estimate_s": note.estimate_s, "reason": note.reason}
    )
    return PlanningMessage(run_id=note.run_id, wall_s=note.wall_s, data=data)


RunEventMessage = Annotated[
    RunStartedMessage
    | PreheatDoneMessage
    | RunEndedMessage
    | GainsAppliedMessage
    | RefusedMessage
    | NoteMessage
    | PlanningMessage,
    Field(discriminator="kind"),
]


class TrippedMessage(_Stamped):
    type: Literal["safety_event"] = "safety_event"
    kind: Literal["tripped"] = "tripped"
    reason: str
    estop: bool = Field(description="an emergency stop (else a safety limit or a fault)")


class ResetMessage(_Stamped):
    type: Literal["safety_event"] = "safety_event"
    kind: Literal["reset"] = "reset"
    reason: str | None = Field(description="a note, e.g. 'nothing to reset'")


SafetyEventMessage = Annotated[TrippedMessage | ResetMessage, Field(discriminator="kind")]


class StatusMessage(_Message):
    """Sent once on connecting: the instrument's health, as GET /api/health."""

    type: Literal["status"] = "status"
    health: dict[str, Any]


WsMessage = Annotated[
    TelemetryMessage | RunEventMessage | SafetyEventMessage | StatusMessage, Field(discriminator="type")
]
WS_MESSAGE_ADAPTER: TypeAdapter[WsMessage] = TypeAdapter(WsMessage)


EventMessage = (
    RunStartedMessage
    | PreheatDoneMessage
    | RunEndedMessage
    | GainsAppliedMessage
    | RefusedMessage
    | TrippedMessage
    | ResetMessage
)


def event_message(ev: m.Event) -> EventMessage | None:
    """The WebSocket message for a loop event; None for the kinds clients are not sent."""
    at = {"tick": ev.tick, "t_s": ev.t_s, "wall_s": ev.wall_s}
    match ev:
        case m.RunStarted():
            return RunStartedMessage(**at, run_id=ev.run_id, data=RunStartedData(seed=ev.seed))
        case m.PreheatDone():
            return PreheatDoneMessage(**at, run_id=ev.run_id, data=PreheatDoneData(start_s=ev.start_s))
        case m.RunEnded():
            data = RunEndedData.model_validate({"state": ev.state, "reason": ev.reason})
            return RunEndedMessage(**at, run_id=ev.run_id, data=data)
        case m.GainsApplied():
            ids = list(ev.request_ids)
            gains = GainsAppliedData(paper=ev.paper, model=ev.model, request_ids=ids, wire=ev.wire)
            return GainsAppliedMessage(**at, run_id=ev.run_id, data=gains)
        case m.Refused():
            return RefusedMessage(**at, run_id=ev.run_id, data=RefusedData(reason=ev.reason))
        case m.Tripped():
            return TrippedMessage(**at, reason=ev.reason, estop=ev.estop)
        case m.ResetDone():
            return ResetMessage(**at, reason=ev.note)
        case m.LoopReady() | m.DriverOpen() | m.DriverFailed() | m.Stats() | m.LoopError():
            return None  # the instrument's own business: health says what clients need of them
        case _:
            assert_never(ev)
