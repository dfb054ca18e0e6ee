"""An emulator of the serial board: protocol v1 over a pseudo-terminal, the
simulated rig's physics behind it.

    python -m smalab.hardware.emulator --channels 1
    # prints: device /dev/pts/N
    smalab serve --rig serial --device /dev/pts/N

    python -m smalab.hardware.emulator --rig rigs/serial-cannula.toml --link /tmp/smalab-board
    smalab serve --rig rigs/serial-cannula.toml     # its [serial] device = "/tmp/smalab-board"

`Board` is the firmware's rules (docs/protocol.md) in Python with time passed
in, tested against the same vectors as the C++ core; `run_pty` is the thin
part: a PTY, the wall clock, and the simulated rig advanced tick by tick with
the outputs the board has on. The rig is the sim driver's (`SimDriver`, the
same physics `smalab serve --rig sim` runs): given a rig file with `[[joint]]`
sections each joint is balanced as the sim driver balances it, and its
encoder's counts go out on the encoder field of the channel its
`encoder_channel` names (docs/protocol.md, "Joints").

The emulator stands in for a board, which no host load delays: where the OS
permits it runs at SCHED_FIFO priority EMULATOR_FIFO_PRIORITY, below the loop's
(without it, on a machine at load 7 on 2 cores, its SAMPLEs were measured up
to 172 ms apart, past the driver's 100 ms comms timeout: docs/hardware.md).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import sys
import time
import tty
from dataclasses import dataclass, field, replace
from pathlib import Path

from smalab.hardware import protocol as p
from smalab.hardware.driver import Reading
from smalab.hardware.sim_driver import SimDriver
from smalab.sim.params import RigParams, RTDParams
from smalab.sim.rig import conversion_ticks

FW_MAX_TRIP_C = 120.0
FW_VERSION = (1, 0)
EMULATOR_FIFO_PRIORITY = 5  # below the loop's 10 (backend/loop/process.py)


@dataclass(frozen=True)
class ChannelReading:
    T_C: float
    rtd_fault: int = 0
    encoder_counts: int = 0


@dataclass
class Board:
    """The board's logic. Feed it bytes and conversions with the time in ms;
    it returns the bytes to send back, and `outputs_mask` is what the output
    pins are now."""

    n_channels: int = 1
    has_encoder: bool = True
    conversion_hz: int = 50
    watchdog_ms: int = 50
    trip_C: float = 95.0
    armed: bool = False
    requested_mask: int = 0
    latched: p.BoardState = p.BoardState(0)
    last_frame_ms: int = 0
    conversion: int = 0
    seq: int = 0
    parser: p.FrameParser = field(default_factory=p.FrameParser)
    last: tuple[ChannelReading, ...] = ()

    @property
    def state(self) -> p.BoardState:
        return self.latched | (p.BoardState.ARMED if self.armed else p.BoardState(0))

    @property
    def outputs_mask(self) -> int:
        if not self.armed or self.latched:
            return 0
        return self.requested_mask & ((1 << self.n_channels) - 1)

    def on_bytes(self, data: bytes, now_ms: int) -> bytes:
        out = b""
        for frame in self.parser.feed(data):
            self.last_frame_ms = now_ms
            out += self._handle(frame)
        return out

    def _ack(self, frame: p.Frame, code: p.AckCode) -> bytes:
        return p.encode(p.MsgType.ACK, frame.seq, p.Ack(frame.type, code).payload())

    def _handle(self, frame: p.Frame) -> bytes:
        lengths = {p.MsgType.HELLO: 0, p.MsgType.OUTPUTS: 1, p.MsgType.CONFIG: 5, p.MsgType.RESET: 0}
        try:
            kind = p.MsgType(frame.type)
        except ValueError:
            kind = None
        if kind not in lengths:
            return self._ack(frame, p.AckCode.UNKNOWN_TYPE)
        assert kind is not None
        if len(frame.payload) != lengths[kind]:
            return self._ack(frame, p.AckCode.BAD_LENGTH)
        if kind is p.MsgType.HELLO:
            hello = p.Hello(p.VERSION, self.n_channels, *FW_VERSION, self.conversion_hz, self.has_encoder)
            return p.encode(p.MsgType.HELLO_REPLY, frame.seq, hello.payload())
        if kind is p.MsgType.OUTPUTS:
            self.requested_mask = frame.payload[0]
            return b""
        if kind is p.MsgType.CONFIG:
            cfg = p.Config.parse(frame.payload)
            if not (5 <= cfg.watchdog_ms <= 1000 and 0.01 <= cfg.trip_C <= FW_MAX_TRIP_C):
                return self._ack(frame, p.AckCode.BAD_VALUE)
            self.watchdog_ms, self.trip_C, self.armed = cfg.watchdog_ms, cfg.trip_C, cfg.armed
            return self._ack(frame, p.AckCode.OK)
        # RESET
        if any(r.rtd_fault or not r.T_C < self.trip_C for r in self.last):
            return self._ack(frame, p.AckCode.REFUSED_HOT)
        self.latched = p.BoardState(0)
        self.requested_mask = 0  # nothing comes back on by itself: the host must ask again
        return self._ack(frame, p.AckCode.OK)

    def tick(self, now_ms: int) -> None:
        """The watchdog: no valid frame for watchdog_ms turns everything off."""
        if now_ms - self.last_frame_ms >= self.watchdog_ms:
            self.latched |= p.BoardState.WATCHDOG_TRIPPED

    def on_conversion(self, readings: tuple[ChannelReading, ...], now_ms: int) -> bytes:
        self.tick(now_ms)
        self.last = readings
        if any(not r.T_C < self.trip_C for r in readings):  # NaN (an unreadable RTD) trips, as on the board
            self.latched |= p.BoardState.OVERTEMP_TRIPPED
        if any(r.rtd_fault for r in readings):
            self.latched |= p.BoardState.SENSOR_TRIPPED
        chans = tuple(
            p.Channel(
                p.centi_C(r.T_C) if math.isfinite(r.T_C) else 0x7FFF,  # the firmware sends NaN as +327.67 °C
                r.rtd_fault,
                r.encoder_counts if self.has_encoder else 0,
            )
            for r in readings
        )
        sample = p.Sample(self.conversion, self.state, self.outputs_mask, self.parser.errors & 0xFF, chans)
        self.conversion = (self.conversion + 1) & 0xFFFF
        frame = p.encode(p.MsgType.SAMPLE, self.seq, sample.payload())
        self.seq = (self.seq + 1) & 0xFF
        return frame


@dataclass(frozen=True)
class Wiring:
    """Which board channel each wire's output and RTD are on, and each joint's encoder."""

    wire_channels: tuple[int, ...]
    joint_channels: tuple[int | None, ...] = ()  # None: a joint with no encoder (a camera)
    has_encoder: bool = True  # the wires' own strain encoders (a rig file's has_encoder)

    @property
    def n_channels(self) -> int:
        used = [*self.wire_channels, *(c for c in self.joint_channels if c is not None)]
        return max(used) + 1

    def readings(self, r: Reading, ambient_C: float) -> tuple[ChannelReading, ...]:
        """Each board channel's reading: its wire's RTD (a channel with no wire reads the room),
        and on its encoder field its joint's encoder, else its wire's, else 0."""
        wire_of = {c: w for w, c in enumerate(self.wire_channels)}
        joint_of = {c: j for j, c in enumerate(self.joint_channels) if c is not None}
        out = []
        for c in range(self.n_channels):
            w = wire_of.get(c)
            T = r.T_C[w] if w is not None else ambient_C
            if c in joint_of and r.joint_counts is not None:
                enc = r.joint_counts[joint_of[c]]
            elif w is not None and self.has_encoder and r.encoder_counts is not None:
                enc = r.encoder_counts[w]
            else:
                enc = 0
            out.append(ChannelReading(float(T), 0, int(enc)))
        return tuple(out)


def _open_pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


def _try_fifo() -> bool:
    """SCHED_FIFO where permitted (a board is not delayed by the host's load); quietly not."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(EMULATOR_FIFO_PRIORITY))
    except (OSError, AttributeError):
        return False
    return True


def run_pty(
    rig: RigParams,
    seed: int,
    has_encoder: bool,
    corrupt_every: int = 0,
    link: str | None = None,
    wiring: Wiring | None = None,
    realtime: bool = True,
) -> None:
    """Serve one board on a new PTY until SIGTERM/SIGINT. Prints the device path first."""
    wiring = wiring if wiring is not None else Wiring(tuple(range(rig.n_wires)), has_encoder=has_encoder)
    if realtime:
        _try_fifo()
    master, slave, name = _open_pty()
    if link:
        if os.path.lexists(link):
            os.unlink(link)
        os.symlink(name, link)
    print(f"device {name}", flush=True)  # noqa: T201  (the one line a caller reads)
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    board = Board(n_channels=wiring.n_channels, has_encoder=has_encoder)
    sim = SimDriver(rig, seed=seed, watchdog_ms=1e9)  # never kicked: the board has its own watchdog
    sim.open()
    tick_ms = rig.tick_s * 1000.0
    conv_every = conversion_ticks(rig)
    t0 = time.monotonic()
    done_ticks = 0
    sent = 0

    def send(data: bytes) -> None:
        nonlocal sent
        if not data:
            return
        if corrupt_every and (sent := sent + 1) % corrupt_every == 0:
            data = bytes((data[0], data[1] ^ 0xFF)) + data[2:]  # a corrupted frame the host must drop
        try:
            os.write(master, data)
        except (BlockingIOError, OSError):
            pass  # nobody reading: a real board's USB buffer drops too

    try:
        while not stop["flag"]:
            select.select([master], [], [], 0.0005)
            now_ms = int((time.monotonic() - t0) * 1000.0)
            try:
                data = os.read(master, 4096)
            except (BlockingIOError, OSError):
                data = b""
            if data:
                send(board.on_bytes(data, now_ms))
            board.tick(now_ms)
            due = int((time.monotonic() - t0) * 1000.0 / tick_ms)
            newest = b""
            while done_ticks < due:
                mask = board.outputs_mask
                sim.write([bool(mask >> c & 1) for c in wiring.wire_channels])
                done_ticks += 1
                if done_ticks % conv_every == 0:
                    readings = wiring.readings(sim.read(), rig.ambient_C)
                    newest = board.on_conversion(readings, int(done_ticks * tick_ms))
            # Behind by more than one conversion (this process was not scheduled): every
            # conversion was made and checked, but only the newest is sent, as a board's
            # full USB buffer would drop the rest. A burst of stale SAMPLEs would reach the
            # host 2 ms apart, each 20 ms of heating: a rate of change the loop trips on.
            send(newest)
    finally:
        sim.close()
        os.close(master)
        os.close(slave)
        if link and os.path.islink(link):
            os.unlink(link)


def _from_rig_file(path: str) -> tuple[RigParams, int, Wiring]:
    """The simulated rig, its seed and the board's wiring of a rig file (driver "serial")."""
    from smalab.backend.rigfile import load_rig_file  # the rig file, read as `smalab serve` reads it

    spec = load_rig_file(Path(path))
    if spec.serial is None:
        raise ValueError(f'{path}: driver "{spec.driver}"; the emulator stands in for driver "serial"')
    wiring = Wiring(spec.serial.channels, spec.serial.joint_channels, spec.file.has_encoder)
    return spec.rig, spec.seed, wiring


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m smalab.hardware.emulator", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--channels", type=int, default=1, help="wires on the board (1-8)")
    ap.add_argument(
        "--rig", default=None, help="a rig file (driver serial): its wires, channels and [[joint]]s"
    )
    ap.add_argument("--seed", type=int, default=None, help="the RTD noise's seed (default: the rig's, or 0)")
    ap.add_argument("--ambient", type=float, default=22.0, help="room temperature, °C")
    ap.add_argument("--noise", type=float, default=0.02, help="RTD noise sd, °C")
    ap.add_argument("--no-encoder", action="store_true", help="a board with no encoder fitted")
    ap.add_argument("--corrupt-every", type=int, default=0, help="corrupt every Nth frame sent (0: none)")
    ap.add_argument("--link", default=None, help="also make this symlink to the PTY")
    ap.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO")
    args = ap.parse_args(argv)
    wiring: Wiring | None = None
    if args.rig is not None:
        try:
            rig, seed, wiring = _from_rig_file(args.rig)
        except (OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)  # noqa: T201
            return 2
    else:
        if not 1 <= args.channels <= p.MAX_CHANNELS:
            print(f"error: --channels must be 1..{p.MAX_CHANNELS}", file=sys.stderr)  # noqa: T201
            return 2
        rig = RigParams(n_wires=args.channels, ambient_C=args.ambient)
        rig = replace(rig, rtd=RTDParams(noise_C=args.noise))
        seed = 0
    seed = args.seed if args.seed is not None else seed
    run_pty(rig, seed, not args.no_encoder, args.corrupt_every, args.link, wiring, not args.no_realtime)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
