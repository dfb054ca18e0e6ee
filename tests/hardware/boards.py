"""The two serial boards the end-to-end tests run against, both on a
pseudo-terminal: the Python emulator (`python -m smalab.hardware.emulator`)
and the firmware itself, cross-compiled for QEMU's mps2-an500 (a Cortex-M7)
with the rig in the loop (`hardware/firmware/run-qemu`). Also a bare host
link that speaks protocol v1 directly, for the tests that need the host to
misbehave (go silent, send corrupted frames).

A rig file (`--rig FILE`, driver serial) is what the emulator simulates; run-qemu
takes it as options instead (`qemu_rig_args`: its channels, room, noise, seed and
each [[joint]] as `--joint A,B,ENC,COUNTS_PER_DEG,MOUNT`), so the firmware stays
free of a file parser."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import serial

from smalab.backend.rigfile import load_rig_file
from smalab.hardware import protocol as p
from smalab.sim.params import EncoderParams, RigParams, ThermalParams, WireParams

ROOT = Path(__file__).resolve().parents[2]
RUN_QEMU = ROOT / "hardware" / "firmware" / "run-qemu"
BACKENDS = ("emulator", "qemu")
BUILD_TIMEOUT_S = 600.0  # a cold cross-build on a busy 2-core machine


def build_firmware() -> Path:
    """Build the QEMU image if its sources changed (run-qemu caches it by their hash); its path."""
    r = subprocess.run(
        ["bash", str(RUN_QEMU), "--build-only"],
        capture_output=True,
        text=True,
        timeout=BUILD_TIMEOUT_S,
        check=False,
    )
    assert r.returncode == 0, f"run-qemu --build-only failed:\n{r.stdout}\n{r.stderr}"
    elf = Path(r.stdout.strip().splitlines()[-1])
    assert elf.is_file(), r.stdout
    return elf


def qemu_rig_args(path: Path) -> list[str]:
    """run-qemu's options for a serial rig file, as the emulator's --rig reads it (its wires on
    their channels, each joint's wires and encoder channel). The firmware's plant has the
    simulated rig's default parameters (plant/rig_params.hpp): a rig file that changes them
    is refused, in words, rather than run as something else."""
    spec = load_rig_file(path)
    if spec.serial is None:
        raise ValueError(f"{path}: not a serial rig file")
    rig = spec.rig
    default = RigParams()
    same = (
        rig.true_wire == WireParams()
        and rig.thermal == ThermalParams()
        and rig.encoder == EncoderParams()
        and (rig.tick_s, rig.current_A) == (default.tick_s, default.current_A)
        and (rig.rtd.lag_s, rig.rtd.conversion_hz) == (default.rtd.lag_s, default.rtd.conversion_hz)
    )
    if not same:
        raise ValueError(f"{path}: the firmware's plant has the default rig (plant/rig_params.hpp); not this")
    wire_ch = spec.serial.channels
    used = [*wire_ch, *(c for c in spec.serial.joint_channels if c is not None)]
    args = ["--channels", str(max(used) + 1), "--ambient", str(rig.ambient_C)]
    args += ["--noise", str(rig.rtd.noise_C), "--seed", str(spec.seed)]
    if not spec.file.has_encoder:
        args.append("--no-encoder")
    for j, enc in zip(rig.joints, spec.serial.joint_channels, strict=True):
        if enc is None:
            raise ValueError(f"{path}: a joint with no encoder channel (the firmware reads encoders)")
        a, b = (wire_ch[w] for w in j.wires)
        args += ["--joint", f"{a},{b},{enc},{j.counts_per_deg},{j.mount}"]
    return args


@dataclass(frozen=True)
class OutputsEvent:
    """One `out` line of the firmware's trace: the outputs or the state changed."""

    ms: int  # emulated ms since power-on
    mask: int
    state: int
    rx_ms: int  # when host bytes last reached the board


@dataclass
class Board:
    backend: str
    proc: subprocess.Popen[str]
    device: str
    trace: Path | None  # the firmware's trace UART (QEMU only)

    def trace_text(self) -> str:
        assert self.trace is not None, "only the QEMU board has a trace"
        return self.trace.read_text(errors="replace")

    def outputs_events(self) -> list[OutputsEvent]:
        pattern = re.compile(r"^out ms=(\d+) mask=0x([0-9a-f]+) state=0x([0-9a-f]+) rx_ms=(\d+)$", re.M)
        return [
            OutputsEvent(int(m[1]), int(m[2], 16), int(m[3], 16), int(m[4]))
            for m in pattern.finditer(self.trace_text())
        ]

    def stats(self) -> list[dict[str, int]]:
        """Every `stats` line of the trace (one a second of emulated time), in order."""
        lines = [ln for ln in self.trace_text().splitlines() if ln.startswith("stats ")]
        return [{k: int(v) for k, v in (w.split("=") for w in ln.split()[1:])} for ln in lines]

    def last_stats(self) -> dict[str, int]:
        stats = self.stats()
        assert stats, self.trace_text()
        return stats[-1]


@contextmanager
def board(backend: str, tmp: Path, *args: str) -> Iterator[Board]:
    """A board on a new PTY until the block ends. args: the emulator's options
    (run-qemu takes the same names)."""
    trace: Path | None = None
    if backend == "emulator":
        cmd = [sys.executable, "-m", "smalab.hardware.emulator", *args]
    elif backend == "qemu":
        trace = tmp / "firmware-trace.log"
        if "--rig" in args:  # run-qemu takes a rig file as options
            i = args.index("--rig")
            args = (*args[:i], *qemu_rig_args(Path(args[i + 1])), *args[i + 2 :])
        cmd = ["bash", str(RUN_QEMU), "--trace", str(trace), *args]  # run-qemu execs QEMU: same pid
    else:
        raise ValueError(backend)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("device /dev/"), line
        yield Board(backend, proc, line.split()[1], trace)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.terminate()
            proc.wait(10)
        if proc.stdout is not None:
            proc.stdout.close()


def wait_until(what: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if what():
            return True
        time.sleep(poll_s)
    return what()


class HostLink:
    """The host's end of protocol v1, with nothing of the serial driver's rules:
    it sends what the test says, when the test says."""

    def __init__(self, device: str) -> None:
        self.port = serial.Serial(device, 460_800, timeout=0, write_timeout=1.0)
        self.parser = p.FrameParser()
        self.seq = 0
        self.samples: list[p.Sample] = []
        self.acks: list[tuple[int, p.Ack]] = []
        self.hello: p.Hello | None = None

    def close(self) -> None:
        self.port.close()

    def send(self, msg_type: p.MsgType, payload: bytes = b"", corrupt: bool = False) -> int:
        seq = self.seq
        self.seq = (self.seq + 1) & 0xFF
        frame = bytearray(p.encode(msg_type, seq, payload))
        if corrupt:
            frame[-1] ^= 0x5A  # a bad CRC
        self.port.write(bytes(frame))
        return seq

    def pump(self) -> None:
        data = self.port.read(self.port.in_waiting or 1)
        for frame in self.parser.feed(data):
            if frame.type == p.MsgType.SAMPLE:
                self.samples.append(p.Sample.parse(frame.payload))
            elif frame.type == p.MsgType.ACK:
                self.acks.append((frame.seq, p.Ack.parse(frame.payload)))
            elif frame.type == p.MsgType.HELLO_REPLY:
                self.hello = p.Hello.parse(frame.payload)

    def ask(self, msg_type: p.MsgType, payload: bytes = b"", timeout_s: float = 10.0) -> p.Ack:
        """Send and wait for the ACK of that frame, retrying once a second."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            seq = self.send(msg_type, payload)
            retry = time.monotonic() + 1.0
            while time.monotonic() < min(retry, end):
                self.pump()
                for a_seq, ack in self.acks:
                    if a_seq == seq:
                        return ack
                time.sleep(0.002)
        raise TimeoutError(f"no ACK of {msg_type.name}")

    def arm(self, watchdog_ms: int = 50, trip_C: float = 95.0) -> None:
        """HELLO, CONFIG armed, outputs off, RESET: what the serial driver does at open."""
        end = time.monotonic() + 10.0
        while self.hello is None and time.monotonic() < end:
            self.send(p.MsgType.HELLO)
            wait_until(lambda: (self.pump(), self.hello is not None)[1], 1.0, 0.002)
        assert self.hello is not None, "no HELLO_REPLY"
        assert self.ask(p.MsgType.CONFIG, p.config_payload(watchdog_ms, trip_C, True)).code == p.AckCode.OK
        self.send(p.MsgType.OUTPUTS, p.outputs_payload([False] * self.hello.n_channels))
        assert self.ask(p.MsgType.RESET).code == p.AckCode.OK

    def drive(self, on: bool, seconds: float, until: Callable[[p.Sample], bool] | None = None) -> bool:
        """One OUTPUTS frame per 2 ms for `seconds` (the instrument's traffic), or
        until a SAMPLE satisfies `until`; True if it did."""
        assert self.hello is not None
        t0 = time.monotonic()
        n = 0
        seen = len(self.samples)
        while time.monotonic() - t0 < seconds:
            self.send(p.MsgType.OUTPUTS, p.outputs_payload([on] + [False] * (self.hello.n_channels - 1)))
            n += 1
            self.pump()
            if until is not None and any(until(s) for s in self.samples[seen:]):
                return True
            seen = len(self.samples)
            time.sleep(max(0.0, t0 + n * 0.002 - time.monotonic()))
        return until is None

    def listen(self, seconds: float, until: Callable[[p.Sample], bool]) -> p.Sample | None:
        """Send nothing; the first SAMPLE from now on that satisfies `until`."""
        seen = len(self.samples)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump()
            for s in self.samples[seen:]:
                if until(s):
                    return s
            seen = len(self.samples)
            time.sleep(0.002)
        return None
