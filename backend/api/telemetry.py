"""WebSocket telemetry: typed messages, and a hub that never backs up.

The pump thread hands the hub each batch of ring rows (about 50 a second,
every tick's samples); the hub builds one JSON text per batch and puts it on
each client's queue. The loop never waits on a client (the pump reads the
loop's shared-memory ring), and no client waits on another: each has its own
sender task. A client's queue is bounded in size (`CLIENT_QUEUE` batches,
`CLIENT_BYTES`) and in time: a batch older than `MAX_AGE_S` when its turn
comes is skipped, so what a slow client gets is late by at most about that.
Skipped batches are counted in the next batch's `dropped`. A client whose
send has not gone through for `STUCK_S` (it is not reading) is dropped:
closed with code `SLOW_CLOSE_CODE` and a reason that says why (the panel
reconnects by itself). A client that reads, however slowly, is not dropped
for losing batches: when the server itself is starved of CPU every client
loses them, and the age bound already keeps what each gets fresh. Run and
safety events are never skipped.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal, assert_never

import numpy as np
from fastapi import WebSocket
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from smalab.backend import derived
from smalab.backend.calibration.force import encoder_strain_sd, sense_stress
from smalab.backend.instrument.listeners import Notification, Telemetry
from smalab.backend.loop import messages as m
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED
from smalab.sim.params import RigParams, WireParams

CLIENT_QUEUE = 64  # batches: about 1.3 s of telemetry
CLIENT_BYTES = 8 << 20  # queued text per client
MAX_AGE_S = 1.0  # a batch older than this when its turn comes is skipped
STUCK_S = 3.0  # a send that has not gone through for this long: the client is dropped
SLOW_CLOSE_CODE = 4008  # "too slow": an application close code (4000-4999)
CLOSE_WAIT_S = 60.0  # how long the close may wait for a client that does not read (a suspended task)
log = logging.getLogger("smalab")
_NOT_DROPPED = ',"dropped":0}'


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


class RefusedData(BaseModel):
    reason: str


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


RunEventMessage = Annotated[
    RunStartedMessage | PreheatDoneMessage | RunEndedMessage | GainsAppliedMessage | RefusedMessage,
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


def _per_wire(a: NDArray[Any]) -> list[list[Any]]:
    return [_clean(a[:, w]) for w in range(a.shape[1])]


def _clean(a: NDArray[Any]) -> list[Any]:
    values: list[Any] = a.tolist()
    if a.dtype.kind == "f":
        return [None if (isinstance(v, float) and math.isnan(v)) else v for v in values]
    return values


@dataclass(frozen=True)
class Sensing:
    """What force sensing inverts: the wire model and its parameters' sds."""

    wire: WireParams
    param_sd: dict[str, float] = field(default_factory=dict)


class MovingMean:
    """The mean of each column over its last n samples, carried across batches.

    Force sensing inverts the strain and the temperature averaged over one PWM
    period: the true temperature ripples with the PWM (about 0.1 °C), the
    strain follows it, the lagged RTD does not, and per tick that is about
    3 MPa of error no sd would cover. NaN samples are left out of the mean.
    """

    def __init__(self, n: int) -> None:
        self.n = max(1, n)
        self._tail: NDArray[np.float64] | None = None

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=np.float64)
        tail = self._tail if self._tail is not None and self._tail.shape[1:] == x.shape[1:] else x[:0]
        full = np.concatenate([tail, x])
        ok = np.isfinite(full)
        csum = np.concatenate([np.zeros((1, *full.shape[1:])), np.cumsum(np.where(ok, full, 0.0), axis=0)])
        ccount = np.concatenate([np.zeros((1, *full.shape[1:])), np.cumsum(ok, axis=0)])
        k = np.arange(len(tail), len(full))
        lo = np.maximum(k + 1 - self.n, 0)
        count = ccount[k + 1] - ccount[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = (csum[k + 1] - csum[lo]) / count
        self._tail = full[max(len(full) - (self.n - 1), 0) :] if self.n > 1 else full[:0]
        return np.where(count > 0, mean, np.nan)


@dataclass
class StressSensor:
    """Section 1's force sensing on the telemetry: per tick, the stress (MPa) that
    the period-mean encoder strain and temperature imply, and its 1 sd."""

    rig: RigParams
    period_ticks: int
    _T: MovingMean = field(init=False)
    _eps: MovingMean = field(init=False)

    def __post_init__(self) -> None:
        self._T = MovingMean(self.period_ticks)
        self._eps = MovingMean(self.period_ticks)

    def __call__(
        self, T: NDArray[np.float64], counts: NDArray[Any], sensing: Sensing
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        eps = self._eps(derived.encoder_strain(counts, self.rig, sensing.wire))
        T_mean = self._T(T)
        conversions = max(1.0, self.period_ticks * self.rig.tick_s * self.rig.rtd.conversion_hz)
        est = sense_stress(
            eps,
            T_mean,
            sensing.wire,
            T_sd_C=max(self.rig.rtd.noise_C, 0.01)
            / math.sqrt(conversions),  # the mean of a period's readings
            strain_sd=encoder_strain_sd(counts, self.rig.encoder, sensing.wire),  # not reduced: quantisation
            param_sd=sensing.param_sd or None,
        )
        return est.sigma_MPa, est.sigma_sd_MPa


def telemetry_message(
    rows: NDArray[np.void],
    rig: RigParams,
    wire: WireParams,
    sensing: Sensing | None = None,
    sensor: StressSensor | None = None,
) -> TelemetryMessage:
    flags = rows["flags"]
    T = rows["T_meas_C"]
    sensor = sensor or StressSensor(rig, 1)
    sigma, sigma_sd = sensor(T, rows["encoder_counts"], sensing or Sensing(wire))
    strain_model, strain_measured = derived.strains(T, rows["encoder_counts"], rig, wire)
    return TelemetryMessage.model_construct(
        type="telemetry",
        n_wires=rig.n_wires,
        tick_s=rig.tick_s,
        tick=rows["tick"].tolist(),
        t_s=rows["t_s"].tolist(),
        wall_s=rows["wall_s"].tolist(),
        run_id=rows["run_id"].tolist(),
        t_traj_s=_clean(rows["t_traj_s"]),
        lateness_us=rows["lateness_us"].astype(np.float64).tolist(),
        running=((flags & RUNNING) != 0).tolist(),
        preheating=((flags & PREHEATING) != 0).tolist(),
        tripped=((flags & TRIPPED) != 0).tolist(),
        T_meas_C=_per_wire(T),
        T_true_C=_per_wire(rows["T_true_C"]),
        T_ref_C=_per_wire(rows["T_ref_C"]),
        width_ms=_per_wire(rows["width_ms"].astype(np.float64)),
        switch=_per_wire(rows["switch"]),
        strain_model=_per_wire(strain_model),
        strain_measured=_per_wire(strain_measured),
        stress_MPa=_per_wire(sigma),
        stress_sd_MPa=_per_wire(sigma_sd),
        dropped=0,
    )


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
            gains = GainsAppliedData(paper=ev.paper, model=ev.model, request_ids=list(ev.request_ids))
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


class _Client:
    """One watcher: its queue of (time queued, text, may be skipped), and how it keeps up."""

    def __init__(self, ws: WebSocket) -> None:
        self.ws = ws
        self.queue: deque[tuple[float, str, bool]] = deque()
        self.bytes = 0
        self.ready = asyncio.Event()
        self.dropped = 0  # skipped since the last batch it got
        self.sending_since: float | None = None
        self.kicked: str | None = None
        self.kick = asyncio.Event()

    def offer(self, now: float, text: str, skippable: bool) -> None:
        self.queue.append((now, text, skippable))
        self.bytes += len(text)
        while len(self.queue) > CLIENT_QUEUE or self.bytes > CLIENT_BYTES:
            i = next((k for k, item in enumerate(self.queue) if item[2]), None)
            if i is None:
                break  # only events queued: they stay
            _, old, _ = self.queue[i]
            del self.queue[i]
            self.bytes -= len(old)
            self.dropped += 1
        self.ready.set()

    def take(self, now: float) -> str | None:
        """The next text worth sending, skipping batches older than MAX_AGE_S."""
        while self.queue:
            t, text, skippable = self.queue.popleft()
            self.bytes -= len(text)
            if skippable and now - t > MAX_AGE_S:
                self.dropped += 1
                continue
            return text
        return None

    def too_slow(self, now: float) -> str | None:
        """Why this client should be dropped now, if it should."""
        if self.sending_since is not None and now - self.sending_since > STUCK_S:
            return f"too slow: nothing taken for {now - self.sending_since:.1f} s"
        return None


class TelemetryHub:
    def __init__(
        self,
        rig: RigParams,
        wire: WireParams,
        sensing: Callable[[], Sensing] | None = None,
        period_ticks: int = 100,
    ) -> None:
        self.rig = rig
        self.wire = wire
        self.sensing = sensing or (lambda: Sensing(wire))
        self.stress = StressSensor(rig, period_ticks)  # its period means run on from batch to batch
        self._stale = True
        self._sensing: Sensing | None = None
        self.clients: set[_Client] = set()
        self.loop: asyncio.AbstractEventLoop | None = None

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def listener(self, note: Notification) -> None:
        """Called from the pump thread."""
        if self.loop is None or not self.clients:
            self._stale = True
            return
        if isinstance(note, Telemetry):
            sensing = self.sensing()
            if self._stale or sensing != self._sensing:  # a gap, or a new calibration: no old means
                self.stress = StressSensor(self.rig, self.stress.period_ticks)
                self._stale, self._sensing = False, sensing
            batch = telemetry_message(note.rows, self.rig, self.wire, sensing, self.stress)
            text = batch.model_dump_json()
        else:
            msg = event_message(note)
            if msg is None:
                return
            text = msg.model_dump_json()
        with contextlib.suppress(RuntimeError):  # the event loop is closing
            self.loop.call_soon_threadsafe(self._fanout, text, isinstance(note, Telemetry), time.monotonic())

    def _fanout(self, text: str, skippable: bool, queued: float | None = None) -> None:
        now = time.monotonic()
        for client in list(self.clients):
            why = client.too_slow(now)
            if why is not None:
                self._drop(client, why)
                continue
            client.offer(queued if queued is not None else now, text, skippable)

    def _drop(self, client: _Client, why: str) -> None:
        self.clients.discard(client)
        client.queue.clear()
        client.bytes = 0
        client.kicked = f"{why}; reconnect to resume"
        client.kick.set()
        log.warning("telemetry client %s dropped: %s", _peer(client.ws), why)

    async def serve(self, ws: WebSocket, hello: StatusMessage) -> None:
        client = _Client(ws)
        await ws.send_text(hello.model_dump_json())
        self.clients.add(client)
        receiver = asyncio.create_task(self._drain_incoming(ws))
        sender = asyncio.create_task(self._send(client))
        kicked = asyncio.create_task(client.kick.wait())
        try:
            await asyncio.wait({receiver, sender, kicked}, return_when=asyncio.FIRST_COMPLETED)
            if client.kicked is not None:
                sender.cancel()  # a send waiting for room has written nothing yet
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(ws.close(SLOW_CLOSE_CODE, client.kicked[:120]), CLOSE_WAIT_S)
        finally:
            self.clients.discard(client)
            for task in (receiver, sender, kicked):
                task.cancel()

    async def _send(self, client: _Client) -> None:
        while True:
            await client.ready.wait()
            client.ready.clear()
            while (text := client.take(time.monotonic())) is not None:
                if client.dropped and text.endswith(_NOT_DROPPED):
                    # `dropped` is the message's last field: say this client's count.
                    text = text[: -len(_NOT_DROPPED)] + f',"dropped":{client.dropped}}}'
                    client.dropped = 0
                client.sending_since = time.monotonic()
                await client.ws.send_text(text)
                client.sending_since = None

    async def _drain_incoming(self, ws: WebSocket) -> None:
        """The telemetry socket is one-way; reading notices the client leaving."""
        with contextlib.suppress(Exception):
            while True:
                await ws.receive_text()


def _peer(ws: WebSocket) -> str:
    return f"{ws.client.host}:{ws.client.port}" if ws.client is not None else "?"
