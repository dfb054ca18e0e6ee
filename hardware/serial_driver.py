"""The serial board's driver: protocol v1 (docs/protocol.md) over pyserial.

Every tick `write` sends one OUTPUTS frame, which is also what feeds the
board's watchdog (`kick` has nothing left to do), and `read` parses whatever
has arrived without waiting. The board sends a SAMPLE per RTD conversion
(50 Hz); none for `comms_timeout_ms`, or a port that fails, is `Fault.COMMS`,
latched until the operator's reset. The board's own latches (watchdog,
over-temperature, sensor) come back as faults too: the loop trips on any.

A cannula's joints (a rig file's `[[joint]]`, `SerialConfig.joint_channels`)
read their angle sensors on the encoder fields of the channels they name:
`Reading.joint_counts`, one per joint (docs/protocol.md, "Joints").

Its settings: `hardware/serial_config.py`; the port under it: `hardware/serial_port.py`;
what a SAMPLE's latches mean: `hardware/serial_faults.py`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from functools import partial

from smalab.hardware import protocol as p
from smalab.hardware.driver import Fault, Reading
from smalab.hardware.registry import DriverSetup
from smalab.hardware.serial_config import SerialConfig
from smalab.hardware.serial_faults import latched_faults
from smalab.hardware.serial_port import BoardError, Port, open_pyserial

# SerialConfig stays importable from here: the loop's config (backend/loop/) imports it so.
__all__ = ["SerialConfig", "SerialDriver", "from_setup"]


class SerialDriver:
    name = "serial"

    def __init__(
        self,
        cfg: SerialConfig,
        port_factory: Callable[[SerialConfig], Port] = open_pyserial,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cfg = cfg
        self.n_channels = len(cfg.channels)
        self.watchdog_ms = float(cfg.watchdog_ms)
        self._factory = port_factory
        self._clock = clock
        self._port: Port | None = None
        self._parser = p.FrameParser()
        self._seq = 0
        self.hello: p.Hello | None = None
        self._sample: p.Sample | None = None
        self._conversion = -1  # unwrapped
        self._last_sample_s = 0.0
        self._lost: str | None = None  # why contact was lost (latched until reset)
        self._reset_pending: int | None = None  # seq of a RESET not yet answered
        self._reset_refused = False
        self._reset_sent_s = 0.0
        self._stale_up_to: int | None = None  # latches in samples up to this conversion predate a reset
        self._acks: list[tuple[int, p.Ack]] = []
        self.last_error: str | None = None

    # -- the exchange ---------------------------------------------------
    def _send(self, msg_type: p.MsgType, payload: bytes = b"") -> int:
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFF
        if self._port is None or self._lost is not None:
            return seq
        try:
            self._port.write(p.encode(msg_type, seq, payload))
        except Exception as exc:  # pyserial raises SerialException / SerialTimeoutException / OSError
            self._lose(f"write to {self.cfg.device} failed: {exc}")
        return seq

    def _pump(self) -> None:
        if self._port is None or self._lost is not None:
            return
        try:
            waiting = self._port.in_waiting
            data = self._port.read(waiting) if waiting else b""
        except Exception as exc:
            self._lose(f"read from {self.cfg.device} failed: {exc}")
            return
        if data:
            for frame in self._parser.feed(data):
                self._handle(frame)

    def _handle(self, frame: p.Frame) -> None:
        try:
            if frame.type == p.MsgType.SAMPLE:
                sample = p.Sample.parse(frame.payload)
                if self._sample is not None:
                    self._conversion += (sample.conversion - self._sample.conversion) & 0xFFFF
                else:
                    self._conversion = sample.conversion
                self._sample = sample
                self._last_sample_s = self._clock()
            elif frame.type == p.MsgType.ACK:
                ack = p.Ack.parse(frame.payload)
                self._acks.append((frame.seq, ack))
                if self._reset_pending == frame.seq and ack.acked_type == p.MsgType.RESET:
                    self._reset_pending = None
                    self._reset_refused = ack.code != p.AckCode.OK
                    # The sample held now is from before the reset: its latches are stale.
                    self._stale_up_to = None if self._reset_refused else self._conversion
            elif frame.type == p.MsgType.HELLO_REPLY:
                self.hello = p.Hello.parse(frame.payload)
        except ValueError as exc:
            self.last_error = f"bad {frame.type:#04x} frame from the board: {exc}"

    def _lose(self, why: str) -> None:
        if self._lost is None:
            self._lost = why
            self.last_error = why

    def _await(self, what: Callable[[], bool], timeout_s: float) -> bool:
        end = self._clock() + timeout_s
        while self._clock() < end:
            self._pump()
            if what() or self._lost is not None:
                return what()
            time.sleep(0.001)
        return what()

    def _config_payload(self) -> bytes:
        return p.config_payload(self.cfg.watchdog_ms, self.cfg.trip_C, self.cfg.armed)

    def _acked(self, seq: int) -> bool:
        return any(a_seq == seq for a_seq, _ in self._acks)

    def _ask(self, msg_type: p.MsgType, payload: bytes = b"") -> p.Ack:
        for _ in range(3):
            seq = self._send(msg_type, payload)
            if self._await(partial(self._acked, seq), self.cfg.answer_timeout_s):
                ack = next(a for a_seq, a in self._acks if a_seq == seq)
                self._acks.clear()
                return ack
        raise BoardError(f"no answer to {msg_type.name} from the board on {self.cfg.device}")

    # -- the Driver interface --------------------------------------------
    def open(self) -> None:
        self._port = self._factory(self.cfg)
        self._lost = None
        try:
            self._port.reset_input_buffer()
            self._handshake()
        except BoardError:
            self.close()
            raise
        self._last_sample_s = self._clock()

    def _handshake(self) -> None:
        for _ in range(3):
            self.hello = None
            self._send(p.MsgType.HELLO)
            if self._await(lambda: self.hello is not None, self.cfg.answer_timeout_s):
                break
        hello = self.hello
        if hello is None:
            raise BoardError(f"no HELLO_REPLY from {self.cfg.device}: is the board's firmware running?")
        if hello.protocol != p.VERSION:
            raise BoardError(f"the board speaks protocol {hello.protocol}; this driver speaks {p.VERSION}")
        if max(self.cfg.channels) >= hello.n_channels:
            raise BoardError(
                f"the rig uses board channel {max(self.cfg.channels)}; "
                f"the board has {hello.n_channels} channels"
            )
        self._check_joint_channels(hello)
        ack = self._ask(
            p.MsgType.CONFIG, p.config_payload(self.cfg.watchdog_ms, self.cfg.trip_C, self.cfg.armed)
        )
        if ack.code != p.AckCode.OK:
            raise BoardError(f"the board refused CONFIG: {ack.code.name}")
        self.write([False] * self.n_channels)
        ack = self._ask(p.MsgType.RESET)
        if ack.code != p.AckCode.OK:
            raise BoardError(
                f"the board refused RESET: {ack.code.name} (a channel is hot or its RTD is faulted)"
            )
        if not self._await(lambda: self._sample is not None and not self._board_latched(), 0.5):
            raise BoardError(f"no SAMPLE from the board within 0.5 s after RESET on {self.cfg.device}")

    def _check_joint_channels(self, hello: p.Hello) -> None:
        """Each joint's encoder must be on a channel the board has, with encoder inputs fitted."""
        for j, ch in enumerate(self.cfg.joint_channels):
            if ch is None:
                continue
            if ch >= hello.n_channels:
                raise BoardError(
                    f"joint {j}'s encoder_channel {ch} is not on the board: it has {hello.n_channels} "
                    f"channels (0 to {hello.n_channels - 1}, its HELLO_REPLY)"
                )
            if not hello.has_encoder:
                raise BoardError(
                    f"joint {j}'s encoder is on channel {ch}, but the board reports no encoder inputs "
                    '(HELLO_REPLY caps bit 0 clear): fit them, or give the joint sensor = "camera"'
                )

    def _board_latched(self) -> bool:
        if self._sample is None:
            return False
        latches = p.BoardState.WATCHDOG_TRIPPED | p.BoardState.OVERTEMP_TRIPPED | p.BoardState.SENSOR_TRIPPED
        return bool(self._sample.state & latches)

    def close(self) -> None:
        port, self._port = self._port, None
        if port is None:
            return
        try:
            if self._lost is None:
                port.write(
                    p.encode(p.MsgType.OUTPUTS, self._seq, p.outputs_payload([False] * p.MAX_CHANNELS))
                )
        except Exception as exc:
            self.last_error = f"could not send the last all-off: {exc}"
        finally:
            try:
                port.close()
            except Exception as exc:
                self.last_error = f"closing {self.cfg.device}: {exc}"

    def write(self, outputs: Sequence[bool]) -> None:
        if len(outputs) != self.n_channels:
            raise ValueError(f"{len(outputs)} outputs for {self.n_channels} wires")
        board = [False] * p.MAX_CHANNELS
        for ch, on in zip(self.cfg.channels, outputs, strict=True):
            board[ch] = bool(on)
        self._send(p.MsgType.OUTPUTS, p.outputs_payload(board))

    def kick(self) -> None:
        """Nothing to do: every OUTPUTS frame `write` sends feeds the board's watchdog."""

    def reset_watchdog(self) -> None:
        """The operator's reset: clear our latched comms fault (reopening the port
        if it failed) and send RESET without waiting. Until the board answers,
        its latches are not reported (it keeps its outputs off meanwhile)."""
        if self._lost is not None:
            self._lost = None
            if self._port is not None:
                try:
                    self._port.close()
                except Exception as exc:
                    self.last_error = str(exc)
            try:
                self._port = self._factory(self.cfg)
            except BoardError as exc:
                self._port = None
                self._lose(str(exc))
                return
            self._parser = p.FrameParser()  # the last sample is held until a new one comes
            self._send(
                p.MsgType.CONFIG, p.config_payload(self.cfg.watchdog_ms, self.cfg.trip_C, self.cfg.armed)
            )
        elif self.cfg.armed and self._sample is not None and not self._sample.state & p.BoardState.ARMED:
            self._send(p.MsgType.CONFIG, self._config_payload())  # the board was re-powered: configure again
        self._reset_refused = False
        self._reset_pending = self._send(p.MsgType.RESET)
        self._reset_sent_s = self._clock()
        self._last_sample_s = self._clock()

    def read(self) -> Reading:
        self._pump()
        faults: set[Fault] = set()
        if self._lost is None and self._clock() - self._last_sample_s > self.cfg.comms_timeout_ms / 1000.0:
            self._lose(f"no SAMPLE from the board for over {self.cfg.comms_timeout_ms:g} ms")
        if self._lost is not None or self._port is None:
            faults.add(Fault.COMMS)
        if (
            self._reset_pending is not None
            and self._clock() - self._reset_sent_s > self.cfg.comms_timeout_ms / 1000.0
        ):
            self._reset_pending = None  # no answer: report the board's latches as they are
        sample = self._sample
        if sample is None:
            nan = (math.nan,) * self.n_channels
            return Reading(T_C=nan, conversion=0, faults=frozenset(faults | {Fault.COMMS}))
        chans = [sample.channels[c] if c < len(sample.channels) else None for c in self.cfg.channels]
        if any(c is None for c in chans):
            faults.add(Fault.COMMS)
        T = tuple(c.T_C if c is not None else math.nan for c in chans)
        if self._stale_up_to is not None and self._conversion > self._stale_up_to:
            self._stale_up_to = None  # a sample from after the reset: its latches count
        if self._reset_pending is None and self._stale_up_to is None:
            faults |= latched_faults(sample.state, chans, self.cfg.armed, self._reset_refused)
        enc = (
            tuple(c.encoder_counts if c is not None else 0 for c in chans)
            if self.cfg.wire_encoders and self.hello is not None and self.hello.has_encoder
            else None
        )
        return Reading(
            T_C=T,
            conversion=max(self._conversion, 0),
            encoder_counts=enc,
            joint_counts=self._joint_counts(sample, faults),
            faults=frozenset(faults),
        )

    def _joint_counts(self, sample: p.Sample, faults: set[Fault]) -> tuple[int, ...] | None:
        """Each joint's encoder counts from its channel's field (0 for a joint with no encoder);
        None on a rig without joints. A SAMPLE without a joint's channel is Fault.COMMS."""
        if not self.cfg.joint_channels:
            return None
        counts = []
        for ch in self.cfg.joint_channels:
            if ch is None:
                counts.append(0)
            elif ch < len(sample.channels):
                counts.append(sample.channels[ch].encoder_counts)
            else:
                faults.add(Fault.COMMS)
                counts.append(0)
        return tuple(counts)

    @property
    def lost(self) -> str | None:
        """Why contact with the board was lost, or None."""
        return self._lost


def from_setup(setup: DriverSetup) -> SerialDriver:
    """The entry point `serial` (smalab.hardware.registry): the board of the rig file's [serial]."""
    if not isinstance(setup.config, SerialConfig):
        raise ValueError("driver serial without its configuration (a [serial] section with the device)")
    return SerialDriver(setup.config)
