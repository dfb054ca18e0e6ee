"""Protocol v1 byte for byte (the shared vectors), the parser's resync, and the
board's rules as the emulator implements them (the firmware's are tested by
GoogleTest against the same vectors)."""

from __future__ import annotations

from pathlib import Path

import pytest

from smalab.hardware import protocol as p
from smalab.hardware.emulator import Board, ChannelReading

VECTORS = Path(__file__).parents[2] / "hardware" / "firmware" / "test" / "vectors.txt"


def vectors() -> dict[str, bytes]:
    out = {}
    for line in VECTORS.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, *hexes = line.split()
            out[name] = bytes(int(h, 16) for h in hexes)
    return out


V = vectors()


def test_crc_check_value() -> None:
    assert p.crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize(
    ("name", "built"),
    [
        ("hello", p.encode(p.MsgType.HELLO, 0)),
        ("outputs_ch0_ch2", p.encode(p.MsgType.OUTPUTS, 7, p.outputs_payload([True, False, True]))),
        ("outputs_all_off", p.encode(p.MsgType.OUTPUTS, 8, p.outputs_payload([False, False]))),
        ("config_armed", p.encode(p.MsgType.CONFIG, 1, p.config_payload(50, 95.0, True))),
        ("config_dry_run", p.encode(p.MsgType.CONFIG, 2, p.config_payload(50, 95.0, False))),
        ("reset", p.encode(p.MsgType.RESET, 3)),
        ("ack_config_ok", p.encode(p.MsgType.ACK, 1, p.Ack(p.MsgType.CONFIG, p.AckCode.OK).payload())),
        (
            "ack_reset_hot",
            p.encode(p.MsgType.ACK, 3, p.Ack(p.MsgType.RESET, p.AckCode.REFUSED_HOT).payload()),
        ),
    ],
)
def test_frames_are_the_documented_bytes(name: str, built: bytes) -> None:
    assert built == V[name]
    assert built.hex(" ").upper() in (Path(__file__).parents[2] / "docs" / "protocol.md").read_text()


def test_sample_and_hello_reply_parse_to_their_fields() -> None:
    (frame,) = p.FrameParser().feed(V["sample_two_channels"])
    assert (frame.type, frame.seq) == (p.MsgType.SAMPLE, 9)
    s = p.Sample.parse(frame.payload)
    assert (s.conversion, s.state, s.outputs_mask, s.rx_errors) == (258, p.BoardState.ARMED, 1, 0)
    assert s.channels == (p.Channel(4567, 0, -123), p.Channel(2200, 0x80, 0))
    assert s.channels[0].T_C == pytest.approx(45.67)
    (frame,) = p.FrameParser().feed(V["sample_watchdog"])
    s = p.Sample.parse(frame.payload)
    assert s.conversion == 65535 and s.state == p.BoardState.WATCHDOG_TRIPPED | p.BoardState.ARMED
    assert s.rx_errors == 3 and s.channels[0].T_centi_C == p.NO_READING
    (frame,) = p.FrameParser().feed(V["hello_reply"])
    assert p.Hello.parse(frame.payload) == p.Hello(1, 2, 1, 0, 50, True)


# A cannula's board (docs/protocol.md, "Joints"): K joints' encoders on the channels' i32 fields.
FOUR = p.Sample(
    1000,
    p.BoardState.ARMED,
    0x01,
    0,
    (p.Channel(4125, 0, 114), p.Channel(3050, 0, -57), p.Channel(2200, 0, 0), p.Channel(2210, 0, 0)),
)
EIGHT = p.Sample(
    40000,
    p.BoardState.ARMED,
    0x41,
    1,
    (
        p.Channel(6012, 0, 398),
        p.Channel(2415, 0, -398),
        p.Channel(5530, 0, 114),
        p.Channel(2398, 0, -57),
        p.Channel(2200, 0, 0),
        p.Channel(2200, 0, 0),
        p.Channel(7100, 0, -(2**31)),
        p.Channel(2205, p.RTD_LOW_THRESHOLD, 2**31 - 1),
    ),
)


@pytest.mark.parametrize(
    ("name", "seq", "sample"), [("sample_four_channels", 11, FOUR), ("sample_eight_channels", 12, EIGHT)]
)
def test_joint_samples_are_the_documented_bytes_both_ways(name: str, seq: int, sample: p.Sample) -> None:
    built = p.encode(p.MsgType.SAMPLE, seq, sample.payload())
    assert built == V[name]
    assert built.hex(" ").upper() in (Path(__file__).parents[2] / "docs" / "protocol.md").read_text()
    (frame,) = p.FrameParser().feed(V[name])
    assert (frame.type, frame.seq) == (p.MsgType.SAMPLE, seq)
    assert p.Sample.parse(frame.payload) == sample
    assert len(frame.payload) == 5 + 7 * len(sample.channels) <= p.MAX_PAYLOAD


def test_a_ninth_channel_does_not_fit_a_frame() -> None:
    nine = p.Sample(0, p.BoardState(0), 0, 0, (p.Channel(2200, 0, 0),) * 9)  # 68 bytes > 64
    with pytest.raises(ValueError, match="exceeds 64"):
        p.encode(p.MsgType.SAMPLE, 0, nine.payload())


def test_parser_finds_frames_after_garbage_and_drops_corrupt_ones() -> None:
    parser = p.FrameParser()
    bad = bytearray(V["config_armed"])
    bad[7] ^= 0x01  # a flipped payload bit: the CRC no longer matches
    stream = b"\x00\xff\x13" + bytes(bad) + V["hello"] + b"\xa5\x01\x02" + V["reset"]
    frames = parser.feed(stream)
    # the truncated frame's header swallows nothing valid: RESET is still found
    assert [(f.type, f.seq) for f in frames] == [(p.MsgType.HELLO, 0), (p.MsgType.RESET, 3)]
    assert parser.errors >= 2


def test_parser_takes_frames_a_byte_at_a_time() -> None:
    parser = p.FrameParser()
    got = []
    for b in V["sample_two_channels"] + V["hello"]:
        got += parser.feed(bytes((b,)))
    assert [f.type for f in got] == [p.MsgType.SAMPLE, p.MsgType.HELLO] and parser.errors == 0


def test_parser_refuses_long_lengths_and_other_versions() -> None:
    parser = p.FrameParser()
    too_long = bytes((p.SOF, 1, 2, 0, 65)) + bytes(67)
    other = bytearray(V["hello"])
    other[1] = 2
    assert parser.feed(too_long + bytes(other) + V["reset"])[-1].type == p.MsgType.RESET
    assert len(parser.feed(b"")) == 0 and parser.errors >= 2


def _board() -> tuple[Board, list[p.Frame]]:
    board = Board(n_channels=2)
    out = p.FrameParser()
    replies: list[p.Frame] = []
    replies += out.feed(board.on_bytes(V["config_armed"] + V["reset"], 0))
    return board, replies


def _ack(data: bytes) -> p.Ack:
    (frame,) = p.FrameParser().feed(data)
    return p.Ack.parse(frame.payload)


def test_board_answers_hello_config_and_reset() -> None:
    board = Board(n_channels=2, has_encoder=True)
    assert board.on_bytes(V["hello"], 0) == V["hello_reply"]
    assert board.on_bytes(V["config_armed"], 1) == V["ack_config_ok"]
    assert board.armed and board.watchdog_ms == 50 and board.trip_C == 95.0


def test_board_watchdog_trips_at_watchdog_ms_of_silence_and_latches() -> None:
    board, _ = _board()
    board.on_bytes(V["outputs_ch0_ch2"], 10)
    assert board.outputs_mask == 0b01  # channel 2 is beyond the board's two
    board.tick(59)
    assert board.outputs_mask == 0b01
    board.tick(60)
    assert board.outputs_mask == 0 and board.latched == p.BoardState.WATCHDOG_TRIPPED
    board.on_bytes(V["outputs_ch0_ch2"], 61)
    assert board.outputs_mask == 0  # latched until RESET
    assert _ack(board.on_bytes(p.encode(p.MsgType.RESET, 4), 62)).code == p.AckCode.OK
    assert board.outputs_mask == 0  # the mask from before the trip does not come back by itself
    board.on_bytes(V["outputs_ch0_ch2"], 63)
    assert board.outputs_mask == 0b01


def test_board_dry_run_holds_outputs_off() -> None:
    board, _ = _board()
    board.on_bytes(V["config_dry_run"], 1)
    board.on_bytes(V["outputs_ch0_ch2"], 2)
    assert board.requested_mask == 0b101 and board.outputs_mask == 0


def test_board_overtemp_and_sensor_trips_and_reset_refused_while_hot() -> None:
    board, _ = _board()
    board.on_bytes(V["outputs_ch0_ch2"], 1)
    frame = board.on_conversion((ChannelReading(95.0), ChannelReading(22.0)), 2)
    (f,) = p.FrameParser().feed(frame)
    s = p.Sample.parse(f.payload)
    assert s.state & p.BoardState.OVERTEMP_TRIPPED and s.outputs_mask == 0
    assert _ack(board.on_bytes(V["reset"], 3)).code == p.AckCode.REFUSED_HOT
    board.on_conversion((ChannelReading(80.0), ChannelReading(22.0, rtd_fault=p.RTD_LOW_THRESHOLD)), 4)
    assert board.latched & p.BoardState.SENSOR_TRIPPED
    assert _ack(board.on_bytes(V["reset"], 5)).code == p.AckCode.REFUSED_HOT
    board.on_conversion((ChannelReading(80.0), ChannelReading(22.0)), 6)
    assert _ack(board.on_bytes(V["reset"], 7)).code == p.AckCode.OK and not board.latched


def test_board_refuses_bad_config_and_lengths_and_types() -> None:
    board, _ = _board()
    too_hot = p.encode(p.MsgType.CONFIG, 9, p.config_payload(50, 121.0, True))
    assert _ack(board.on_bytes(too_hot, 1)).code == p.AckCode.BAD_VALUE and board.trip_C == 95.0
    fast = p.encode(p.MsgType.CONFIG, 10, p.config_payload(4, 90.0, True))
    assert _ack(board.on_bytes(fast, 2)).code == p.AckCode.BAD_VALUE and board.watchdog_ms == 50
    assert _ack(board.on_bytes(p.encode(p.MsgType.OUTPUTS, 11, b"\x01\x02"), 3)).code == p.AckCode.BAD_LENGTH
    assert _ack(board.on_bytes(p.encode(0x7F, 12), 4)).code == p.AckCode.UNKNOWN_TYPE


def test_board_conversion_counter_wraps() -> None:
    board, _ = _board()
    board.conversion = 65535
    a = p.Sample.parse(p.FrameParser().feed(board.on_conversion((ChannelReading(22.0),) * 2, 1))[0].payload)
    b = p.Sample.parse(p.FrameParser().feed(board.on_conversion((ChannelReading(22.0),) * 2, 2))[0].payload)
    assert (a.conversion, b.conversion) == (65535, 0)


def test_board_treats_an_unreadable_rtd_as_hot_like_the_firmware() -> None:
    board, _ = _board()
    frame = board.on_conversion((ChannelReading(float("nan")), ChannelReading(22.0)), 1)
    s = p.Sample.parse(p.FrameParser().feed(frame)[0].payload)
    assert s.channels[0].T_centi_C == 0x7FFF and s.state & p.BoardState.OVERTEMP_TRIPPED
    assert _ack(board.on_bytes(V["reset"], 2)).code == p.AckCode.REFUSED_HOT
