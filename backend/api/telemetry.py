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

The messages are in `ws_messages`, a batch's building (and force sensing) in
`telemetry_batch`; other modules import them from there.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import deque
from collections.abc import Callable

from fastapi import WebSocket

from smalab.backend import derived
from smalab.backend.api.telemetry_batch import Sensing, StressSensor, telemetry_message
from smalab.backend.api.telemetry_joints import JOINT_FIELDS, JointRunOf, JointTelemetry
from smalab.backend.api.ws_messages import StatusMessage, event_message, note_message, planning_message
from smalab.backend.instrument.listeners import NoteAdded, Notification, PlanningNote, Telemetry
from smalab.sim.params import RigParams, WireParams

CLIENT_QUEUE = 64  # batches: about 1.3 s of telemetry
CLIENT_BYTES = 8 << 20  # queued text per client
MAX_AGE_S = 1.0  # a batch older than this when its turn comes is skipped
STUCK_S = 3.0  # a send that has not gone through for this long: the client is dropped
SLOW_CLOSE_CODE = 4008  # "too slow": an application close code (4000-4999)
CLOSE_WAIT_S = 60.0  # how long the close may wait for a client that does not read (a suspended task)
# No permessage-deflate on this server's WebSockets (uvicorn offers it by default, and browsers
# and the websockets client accept): it compresses every batch once per client, in the event
# loop. Measured (benchmarks/health_ws_connect.py, 50 clients, 20x): 56 % of the event loop's
# samples were zlib, and GET /api/health took up to 14 s. Telemetry goes over a lab's LAN.
PER_MESSAGE_DEFLATE = False
log = logging.getLogger("smalab")
_NOT_DROPPED = ',"dropped":0}'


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
        joint_run: JointRunOf | None = None,
    ) -> None:
        self.rig = rig
        self.joints = JointTelemetry(rig, wire, period_ticks, joint_run or (lambda _rid: None))
        self.wire = wire
        self.sensing = sensing or (lambda: Sensing(wire))
        # Its period means and the wires' history run on from batch to batch (joined midway: no
        # history, nothing sensed until the next run's start).
        self.stress = StressSensor(rig, period_ticks, from_start=False)
        self.model = derived.ModelStrains(rig, wire)  # the model wires' history, from batch to batch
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
            if isinstance(note, Telemetry):
                self.model(note.rows["T_meas_C"], note.rows["run_id"])  # the history needs every row
                self.stress.follow(note.rows["T_meas_C"], note.rows["run_id"], self.sensing().wire)
            return
        if isinstance(note, Telemetry):
            sensing = self.sensing()
            if self._stale or sensing != self._sensing:  # a gap, or a new calibration: no old means
                branch = self.stress.branch  # followed through every row: the history holds
                self.stress = StressSensor(self.rig, self.stress.period_ticks, from_start=False)
                self.stress.branch = branch
                self._stale, self._sensing = False, sensing
            batch = telemetry_message(note.rows, self.rig, self.wire, sensing, self.stress, self.model)
            joint_fields = self.joints.fields(note.rows)
            if joint_fields:  # additive: a rig without joints sends exactly what it did
                batch = batch.model_copy(update=joint_fields)
            text = batch.model_dump_json(exclude=None if joint_fields else JOINT_FIELDS)
        elif isinstance(note, NoteAdded):
            text = note_message(note.run_id, note.record).model_dump_json()
        elif isinstance(note, PlanningNote):
            text = planning_message(note).model_dump_json()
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
