"""The serial driver's exchange with the board, byte for byte, with no board:
a scripted port checks every write and answers as the board would
(pymeasure's expected_protocol, in spirit); a port backed by the emulator's
`Board` checks behaviour over time with the clock passed in."""

from __future__ import annotations

from pathlib import Path

import pytest

from smalab.hardware import protocol as p
from smalab.hardware.driver import Fault
from smalab.hardware.emulator import Board, ChannelReading
from smalab.hardware.serial_config import SerialConfig
from smalab.hardware.serial_driver import SerialDriver
from smalab.hardware.serial_port import BoardError
from tests.hardware.boards import board


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        self.t += 0.0001  # every look at the clock costs 0.1 ms: waits end
        return self.t


class ScriptedPort:
    """Every write must be the next expected bytes; its reply becomes readable."""

    def __init__(self, script: list[tuple[bytes, bytes]]) -> None:
        self.script = list(script)
        self.rx = bytearray()
        self.closed = False
        self.writes: list[bytes] = []

    @property
    def in_waiting(self) -> int:
        return len(self.rx)

    def read(self, size: int = 1) -> bytes:
        out = bytes(self.rx[:size])
        del self.rx[:size]
        return out

    def write(self, data: bytes, /) -> int:
        self.writes.append(bytes(data))
        assert self.script, f"unexpected write {data.hex(' ')}"
        expected, reply = self.script.pop(0)
        assert data == expected, f"wrote {data.hex(' ')}, expected {expected.hex(' ')}"
        self.rx += reply
        return len(data)

    def reset_input_buffer(self) -> None:
        self.rx.clear()

    def close(self) -> None:
        self.closed = True


def sample(conv: int, T: tuple[float, ...], state: p.BoardState = p.BoardState.ARMED, seq: int = 0) -> bytes:
    chans = tuple(p.Channel(p.centi_C(t), 0, 10 * i) for i, t in enumerate(T))
    return p.encode(p.MsgType.SAMPLE, seq, p.Sample(conv, state, 0, 0, chans).payload())


def ack(seq: int, of: p.MsgType, code: p.AckCode = p.AckCode.OK) -> bytes:
    return p.encode(p.MsgType.ACK, seq, p.Ack(of, code).payload())


HELLO_REPLY = p.encode(p.MsgType.HELLO_REPLY, 0, p.Hello(1, 2, 1, 0, 50, True).payload())
OPEN_SCRIPT = [
    (bytes.fromhex("A5 01 01 00 00 44 C5"), HELLO_REPLY),  # HELLO seq 0
    (p.encode(p.MsgType.CONFIG, 1, p.config_payload(50, 95.0, True)), ack(1, p.MsgType.CONFIG)),
    (p.encode(p.MsgType.OUTPUTS, 2, b"\x00"), b""),
    (p.encode(p.MsgType.RESET, 3), ack(3, p.MsgType.RESET) + sample(7, (22.5, 23.0))),
]


def opened(script: list[tuple[bytes, bytes]], **cfg: object) -> tuple[SerialDriver, ScriptedPort, Clock]:
    port = ScriptedPort(OPEN_SCRIPT + script)
    clock = Clock()
    cfg = {"device": "/dev/fake", "channels": (1, 0), **cfg}
    driver = SerialDriver(SerialConfig(**cfg), port_factory=lambda _: port, clock=clock)  # type: ignore[arg-type]
    driver.open()
    return driver, port, clock


def test_open_is_hello_config_outputs_off_reset_then_a_sample() -> None:
    driver, port, _ = opened([])
    assert not port.script  # every expected frame was written, in order
    r = driver.read()
    assert r.faults == frozenset() and r.conversion == 7
    assert r.T_C == (23.0, 22.5)  # wire 0 is board channel 1
    assert r.encoder_counts == (10, 0)
    assert driver.hello == p.Hello(1, 2, 1, 0, 50, True)


def test_write_sends_one_outputs_frame_with_the_wires_channels() -> None:
    driver, port, _ = opened(
        [
            (p.encode(p.MsgType.OUTPUTS, 4, b"\x02"), b""),  # wire 0 on = board channel 1
            (p.encode(p.MsgType.OUTPUTS, 5, b"\x03"), b""),
        ]
    )
    driver.write([True, False])
    driver.kick()  # nothing: the OUTPUTS frame was the kick
    driver.write([True, True])
    assert not port.script


def test_close_sends_all_off_and_closes() -> None:
    driver, port, _ = opened([(p.encode(p.MsgType.OUTPUTS, 4, b"\x00"), b"")])
    driver.close()
    assert port.closed and not port.script


def test_dry_run_config_does_not_arm() -> None:
    script = list(OPEN_SCRIPT)
    script[1] = (p.encode(p.MsgType.CONFIG, 1, p.config_payload(50, 95.0, False)), ack(1, p.MsgType.CONFIG))
    script[3] = (script[3][0], ack(3, p.MsgType.RESET) + sample(7, (22.5, 23.0), p.BoardState(0)))
    port = ScriptedPort(script)
    cfg = SerialConfig("/dev/fake", channels=(0, 1), armed=False)
    driver = SerialDriver(cfg, port_factory=lambda _: port, clock=Clock())
    driver.open()
    assert driver.read().faults == frozenset()  # not armed is what a dry run expects


@pytest.mark.parametrize(
    ("reply", "message"),
    [
        (p.encode(p.MsgType.HELLO_REPLY, 0, p.Hello(2, 2, 1, 0, 50, True).payload()), "protocol 2"),
        (p.encode(p.MsgType.HELLO_REPLY, 0, p.Hello(1, 1, 1, 0, 50, True).payload()), "has 1 channels"),
    ],
)
def test_open_refuses_a_board_it_cannot_use(reply: bytes, message: str) -> None:
    port = ScriptedPort([(OPEN_SCRIPT[0][0], reply)])
    driver = SerialDriver(
        SerialConfig("/dev/fake", channels=(0, 1)), port_factory=lambda _: port, clock=Clock()
    )
    with pytest.raises(BoardError, match=message):
        driver.open()
    assert port.closed


def test_open_gives_up_on_a_silent_port() -> None:
    port = ScriptedPort([(OPEN_SCRIPT[0][0], b"")] * 3)
    cfg = SerialConfig("/dev/fake", answer_timeout_s=0.01)
    driver = SerialDriver(cfg, port_factory=lambda _: port, clock=Clock())
    with pytest.raises(BoardError, match="no HELLO_REPLY"):
        driver.open()


def test_garbage_and_corrupt_frames_are_skipped() -> None:
    driver, port, _ = opened([])
    bad = bytearray(sample(8, (99.0, 99.0)))
    bad[-1] ^= 0xFF
    port.rx += b"\x00\x13\xa5" + bytes(bad) + sample(9, (30.0, 31.0))
    r = driver.read()
    assert r.conversion == 9 and r.T_C == (31.0, 30.0) and r.faults == frozenset()
    assert driver._parser.errors >= 2


def test_board_latches_become_faults() -> None:
    driver, port, _ = opened([])
    port.rx += sample(8, (22.0, 22.0), p.BoardState.ARMED | p.BoardState.WATCHDOG_TRIPPED)
    assert Fault.WATCHDOG in driver.read().faults
    port.rx += sample(9, (22.0, 22.0), p.BoardState.ARMED | p.BoardState.OVERTEMP_TRIPPED)
    assert Fault.BOARD_OVERTEMP in driver.read().faults
    chans = (p.Channel(2200, p.RTD_HIGH_THRESHOLD, 0), p.Channel(2200, p.REFIN_HIGH, 0))
    port.rx += p.encode(p.MsgType.SAMPLE, 0, p.Sample(10, p.BoardState.ARMED, 0, 0, chans).payload())
    assert driver.read().faults >= {Fault.SENSOR_OPEN, Fault.SENSOR_FAULT}
    port.rx += sample(11, (22.0, 22.0), p.BoardState(0))  # a board that lost its CONFIG: re-powered
    assert Fault.COMMS in driver.read().faults
    # a sensor latch whose fault has gone (the chip's register cleared) still counts
    port.rx += sample(12, (22.0, 22.0), p.BoardState.ARMED | p.BoardState.SENSOR_TRIPPED)
    assert Fault.SENSOR_FAULT in driver.read().faults


def test_silence_is_a_comms_fault_latched_until_reset() -> None:
    driver, port, clock = opened(
        [
            (p.encode(p.MsgType.CONFIG, 4, p.config_payload(50, 95.0, True)), ack(4, p.MsgType.CONFIG)),
            (p.encode(p.MsgType.RESET, 5), ack(5, p.MsgType.RESET)),
        ]
    )
    clock.t += 0.099
    assert driver.read().faults == frozenset()
    clock.t += 0.002
    assert Fault.COMMS in driver.read().faults
    port.rx += sample(8, (22.0, 22.0))
    assert Fault.COMMS in driver.read().faults  # latched: the operator resets
    driver.reset_watchdog()  # reopens the port, CONFIG again, RESET
    assert driver.read().faults == frozenset() and not port.script


def test_a_port_that_fails_is_a_comms_fault() -> None:
    driver, port, _ = opened([])

    def broken(size: int = 1) -> bytes:
        raise OSError(5, "Input/output error")

    port.read = broken  # type: ignore[method-assign]
    port.rx += b"\x00"
    r = driver.read()
    assert Fault.COMMS in r.faults and "Input/output error" in (driver.lost or "")


class BoardPort:
    """A port wired to the emulator's Board, with time in ms from the clock."""

    def __init__(self, board: Board, clock: Clock) -> None:
        self.board, self.clock, self.rx = board, clock, bytearray()

    def now_ms(self) -> int:
        return int(self.clock.t * 1000)

    @property
    def in_waiting(self) -> int:
        return len(self.rx)

    def read(self, size: int = 1) -> bytes:
        out = bytes(self.rx[:size])
        del self.rx[:size]
        return out

    def write(self, data: bytes, /) -> int:
        self.rx += self.board.on_bytes(data, self.now_ms())
        return len(data)

    def convert(self, T: float) -> None:
        self.rx += self.board.on_conversion((ChannelReading(T),), self.now_ms())

    def reset_input_buffer(self) -> None:
        self.rx.clear()

    def close(self) -> None:
        pass


def test_against_the_board_rules_reset_is_refused_while_hot() -> None:
    clock = Clock()
    board = Board(n_channels=1)
    port = BoardPort(board, clock)
    port.convert(25.0)
    driver = SerialDriver(SerialConfig("/dev/fake", trip_C=60.0), port_factory=lambda _: port, clock=clock)
    board_on_bytes = board.on_bytes

    def on_bytes(data: bytes, now_ms: int) -> bytes:  # at open only: a conversion right after RESET
        out = board_on_bytes(data, now_ms)
        return out + (
            board.on_conversion((ChannelReading(25.0),), now_ms) if data[2] == p.MsgType.RESET else b""
        )

    board.on_bytes = on_bytes  # type: ignore[method-assign]
    driver.open()
    board.on_bytes = board_on_bytes  # type: ignore[method-assign]  # from here, conversions at their pace
    driver.write([True])
    assert board.outputs_mask == 1
    port.convert(61.0)  # over the board's own 60 °C trip
    assert Fault.BOARD_OVERTEMP in driver.read().faults and board.outputs_mask == 0
    driver.reset_watchdog()
    assert Fault.BOARD_OVERTEMP in driver.read().faults  # refused: still hot
    port.convert(40.0)
    driver.reset_watchdog()  # accepted; the sample held is from before it
    driver.write([True])
    assert driver.read().faults == frozenset(), "a stale pre-reset sample must not trip again"
    assert board.outputs_mask == 1
    port.convert(40.0)  # the first sample after the reset: no latch
    assert driver.read().faults == frozenset()


def test_reset_reconfigures_a_board_that_was_re_powered() -> None:
    driver, port, _ = opened(
        [
            (p.encode(p.MsgType.CONFIG, 4, p.config_payload(50, 95.0, True)), ack(4, p.MsgType.CONFIG)),
            (p.encode(p.MsgType.RESET, 5), ack(5, p.MsgType.RESET) + sample(9, (22.0, 22.0))),
        ]
    )
    port.rx += sample(8, (22.0, 22.0), p.BoardState.WATCHDOG_TRIPPED)  # booted again: unarmed, tripped
    assert Fault.COMMS in driver.read().faults
    driver.reset_watchdog()
    assert not port.script  # CONFIG, then RESET
    assert driver.read().faults == frozenset()


def test_the_port_is_opened_exclusively_a_second_open_fails_in_words(tmp_path: Path) -> None:
    """On the emulator's PTY through pyserial: while one driver has the board, a second
    (another smalab serve, say) is refused, and the port is free again once closed."""
    with board("emulator", tmp_path, "--channels", "1") as b:
        first = SerialDriver(SerialConfig(device=b.device))
        first.open()
        try:
            assert first.hello is not None
            second = SerialDriver(SerialConfig(device=b.device))
            with pytest.raises(BoardError) as err:
                second.open()
            assert f"cannot open {b.device}: another program has it open" in str(err.value)
            assert first.lost is None  # the refused open left the first one's link alone
        finally:
            first.close()
        third = SerialDriver(SerialConfig(device=b.device))
        third.open()
        assert third.hello is not None
        third.close()
