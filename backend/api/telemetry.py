"""WebSocket telemetry: typed messages, and a hub that never backs up.

The pump thread hands the hub each batch of ring rows (about 50 a second,
every tick's samples); the hub builds one JSON text per batch and puts it on
each client's bounded queue. A client that cannot keep up loses its oldest
batches (counted in `dropped`), never the loop's time nor the other clients'.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import WebSocket
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from smalab.backend.calibration.force import encoder_strain_sd, sense_stress
from smalab.backend.loop import messages as m
from smalab.backend.loop.ring import PREHEATING, RUNNING, TRIPPED
from smalab.sim import constitutive, geometry
from smalab.sim.params import RigParams, WireParams

CLIENT_QUEUE = 256  # batches: about 5 s of telemetry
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


class RunEventMessage(_Message):
    type: Literal["run_event"] = "run_event"
    kind: str = Field(description="run_started, preheat_done, run_ended, gains_applied, refused")
    run_id: int | None
    tick: int
    t_s: float
    wall_s: float
    data: dict[str, Any]


class SafetyEventMessage(_Message):
    type: Literal["safety_event"] = "safety_event"
    kind: Literal["tripped", "reset"]
    reason: str | None
    tick: int
    t_s: float
    wall_s: float


class StatusMessage(_Message):
    """Sent once on connecting: the instrument's health, as GET /api/health."""

    type: Literal["status"] = "status"
    health: dict[str, Any]


WsMessage = Annotated[
    TelemetryMessage | RunEventMessage | SafetyEventMessage | StatusMessage, Field(discriminator="type")
]
WS_MESSAGE_ADAPTER: TypeAdapter[WsMessage] = TypeAdapter(WsMessage)

RUN_EVENTS = {"run_started", "preheat_done", "run_ended", "gains_applied", "refused"}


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
        eps = self._eps(geometry.measured_strain(counts, self.rig.encoder, sensing.wire))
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
        strain_model=_per_wire(constitutive.strain(T, rig.load.sigma_MPa, wire)),
        strain_measured=_per_wire(geometry.measured_strain(rows["encoder_counts"], rig.encoder, wire)),
        stress_MPa=_per_wire(sigma),
        stress_sd_MPa=_per_wire(sigma_sd),
        dropped=0,
    )


def event_message(ev: m.Event) -> RunEventMessage | SafetyEventMessage | None:
    if ev.kind in ("tripped", "reset"):
        return SafetyEventMessage(
            kind=ev.kind,
            reason=ev.data.get("reason"),
            tick=ev.tick,
            t_s=ev.t_s,
            wall_s=ev.wall_s,
        )
    if ev.kind in RUN_EVENTS:
        return RunEventMessage(
            kind=ev.kind, run_id=ev.run_id, tick=ev.tick, t_s=ev.t_s, wall_s=ev.wall_s, data=ev.data
        )
    return None


class _Client:
    def __init__(self, ws: WebSocket) -> None:
        self.ws = ws
        self.queue: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
        self.dropped = 0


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

    def listener(self, kind: str, payload: Any) -> None:
        """Called from the pump thread."""
        if self.loop is None or not self.clients:
            self._stale = True
            return
        if kind == "telemetry":
            sensing = self.sensing()
            if self._stale or sensing != self._sensing:  # a gap, or a new calibration: no old means
                self.stress = StressSensor(self.rig, self.stress.period_ticks)
                self._stale, self._sensing = False, sensing
            batch = telemetry_message(payload, self.rig, self.wire, sensing, self.stress)
            text = batch.model_dump_json()
        else:
            msg = event_message(payload)
            if msg is None:
                return
            text = msg.model_dump_json()
        with contextlib.suppress(RuntimeError):  # the event loop is closing
            self.loop.call_soon_threadsafe(self._fanout, text)

    def _fanout(self, text: str) -> None:
        for client in list(self.clients):
            if client.queue.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    client.queue.get_nowait()
                client.dropped += 1
            client.queue.put_nowait(text)

    async def serve(self, ws: WebSocket, hello: StatusMessage) -> None:
        client = _Client(ws)
        await ws.send_text(hello.model_dump_json())
        self.clients.add(client)
        receiver = asyncio.create_task(self._drain_incoming(ws))
        try:
            while True:
                getter = asyncio.create_task(client.queue.get())
                done, _ = await asyncio.wait({getter, receiver}, return_when=asyncio.FIRST_COMPLETED)
                if receiver in done:
                    getter.cancel()
                    return
                text = getter.result()
                if client.dropped and text.endswith(_NOT_DROPPED):
                    # `dropped` is the message's last field: say this client's count.
                    text = text[: -len(_NOT_DROPPED)] + f',"dropped":{client.dropped}}}'
                    client.dropped = 0
                await ws.send_text(text)
        finally:
            self.clients.discard(client)
            receiver.cancel()

    async def _drain_incoming(self, ws: WebSocket) -> None:
        """The telemetry socket is one-way; reading notices the client leaving."""
        with contextlib.suppress(Exception):
            while True:
                await ws.receive_text()
