"""A cannula on the serial board, without a board: the driver fills `Reading.joint_counts` from
each joint's encoder_channel (the 4-channel SAMPLE vector as the board's reply), refuses in
words a joint encoder the board does not have, the rig file refuses what cannot be wired, and
the emulator puts each joint's counts on its channel's field (docs/protocol.md, "Joints")."""

from __future__ import annotations

from pathlib import Path

import pytest

from smalab.backend.rigfile import RigFileError, load_rig_file, parse_rig_file
from smalab.hardware import protocol as p
from smalab.hardware.driver import Fault, Reading
from smalab.hardware.emulator import Wiring
from smalab.hardware.serial_config import SerialConfig
from smalab.hardware.serial_driver import SerialDriver
from smalab.hardware.serial_port import BoardError
from tests.hardware.test_protocol import V
from tests.hardware.test_serial_driver import Clock, ScriptedPort, ack

ROOT = Path(__file__).resolve().parents[2]
CANNULA = ROOT / "rigs" / "serial-cannula.toml"


def hello_reply(n_channels: int, encoder: bool = True) -> bytes:
    return p.encode(p.MsgType.HELLO_REPLY, 0, p.Hello(1, n_channels, 1, 0, 50, encoder).payload())


def cannula_driver(
    joint_channels: tuple[int | None, ...], board_sample: bytes, wires: tuple[int, ...] = (0, 1, 2, 3)
) -> SerialDriver:
    """Opened against a scripted 4-channel board whose first SAMPLE is `board_sample`."""
    script = [
        (p.encode(p.MsgType.HELLO, 0), hello_reply(4)),
        (p.encode(p.MsgType.CONFIG, 1, p.config_payload(50, 95.0, True)), ack(1, p.MsgType.CONFIG)),
        (p.encode(p.MsgType.OUTPUTS, 2, b"\x00"), b""),
        (p.encode(p.MsgType.RESET, 3), ack(3, p.MsgType.RESET) + board_sample),
    ]
    port = ScriptedPort(script)
    cfg = SerialConfig("/dev/fake", channels=wires, joint_channels=joint_channels, wire_encoders=False)
    driver = SerialDriver(cfg, port_factory=lambda _: port, clock=Clock())
    driver.open()
    assert not port.script
    return driver


def test_the_driver_reads_each_joint_on_its_encoder_channel() -> None:
    # The vector's board: ch 0 encoder 114 (joint 0, +10.0°), ch 1 encoder -57 (joint 1, -5.0°).
    r = cannula_driver((0, 1), V["sample_four_channels"]).read()
    assert r.faults == frozenset() and r.conversion == 1000
    assert r.joint_counts == (114, -57)
    assert r.encoder_counts is None  # has_encoder = false: the channels' encoders are the joints'
    assert r.T_C == (41.25, 30.5, 22.0, 22.1)
    # The mapping follows the rig file, not the channel order; a camera joint reads 0.
    assert cannula_driver((1, 0), V["sample_four_channels"]).read().joint_counts == (-57, 114)
    assert cannula_driver((None, 0), V["sample_four_channels"]).read().joint_counts == (0, 114)


def test_a_rig_without_joints_reads_no_joint_counts() -> None:
    assert cannula_driver((), V["sample_four_channels"]).read().joint_counts is None


def test_a_sample_without_a_joints_channel_is_a_comms_fault() -> None:
    two = p.Sample(5, p.BoardState.ARMED, 0, 0, (p.Channel(2200, 0, 7), p.Channel(2200, 0, 8)))
    driver = cannula_driver((0, 3), p.encode(p.MsgType.SAMPLE, 0, two.payload()), wires=(0, 1))
    r = driver.read()  # the wires' channels came; joint 1's channel 3 did not
    assert r.T_C == (22.0, 22.0) and r.joint_counts == (7, 0)
    assert Fault.COMMS in r.faults


@pytest.mark.parametrize(
    ("reply", "joints", "message"),
    [
        (hello_reply(2), (0, 3), "joint 1's encoder_channel 3 is not on the board: it has 2 channels"),
        (hello_reply(4, encoder=False), (0, 1), "board reports no encoder inputs"),
    ],
)
def test_open_refuses_a_joint_encoder_the_board_does_not_have(
    reply: bytes, joints: tuple[int, ...], message: str
) -> None:
    port = ScriptedPort([(p.encode(p.MsgType.HELLO, 0), reply)])
    cfg = SerialConfig("/dev/fake", channels=(0, 1), joint_channels=joints, wire_encoders=False)
    driver = SerialDriver(cfg, port_factory=lambda _: port, clock=Clock())
    with pytest.raises(BoardError, match=message):
        driver.open()
    assert port.closed and not port.script  # nothing configured, nothing armed


def test_the_cannula_rig_file_gives_the_driver_its_joint_channels() -> None:
    spec = load_rig_file(CANNULA)
    assert spec.serial is not None
    assert spec.serial.channels == (0, 1, 2, 3) and spec.serial.joint_channels == (0, 1)
    assert not spec.serial.wire_encoders
    assert [j.wires for j in spec.rig.joints] == [(0, 1), (2, 3)]


def _cannula_text(**top: str) -> str:
    text = CANNULA.read_text()
    for key, value in top.items():
        text = text.replace(f"{key} = false", f"{key} = {value}")
    return text


def test_the_rig_file_refuses_a_joint_encoder_on_a_wires_strain_encoder() -> None:
    with pytest.raises(RigFileError, match="joint\\[0\\].encoder_channel") as err:
        parse_rig_file(_cannula_text(has_encoder="true"), "c.toml")
    assert "board channel 0's encoder input is wire 0's strain encoder" in str(err.value)
    # On a channel no wire uses it is fine (the board must have it: checked at HELLO).
    text = _cannula_text(has_encoder="true").replace("encoder_channel = 0 ", "encoder_channel = 5 ")
    text = text.replace("encoder_channel = 1 ", "encoder_channel = 6 ")
    assert [j.encoder_channel for j in parse_rig_file(text, "c.toml").joint] == [5, 6]


def test_the_s626_rig_file_refuses_a_counter_the_card_does_not_have() -> None:
    text = (ROOT / "rigs" / "s626-cannula.toml").read_text()
    text = text.replace("encoder_channel = 1 ", "encoder_channel = 6 ")
    with pytest.raises(RigFileError, match="the Sensoray 626 has counters 0 to 5; got 6"):
        parse_rig_file(text, "s.toml")


def test_the_emulator_puts_each_joint_on_its_channels_encoder_field() -> None:
    wiring = Wiring(wire_channels=(0, 1, 3, 4), joint_channels=(2, None), has_encoder=True)
    assert wiring.n_channels == 5
    r = Reading(
        T_C=(30.0, 31.0, 32.0, 33.0), conversion=1, encoder_counts=(5, 6, 7, 8), joint_counts=(99, 42)
    )
    chans = wiring.readings(r, ambient_C=22.0)
    assert [c.T_C for c in chans] == [30.0, 31.0, 22.0, 32.0, 33.0]  # ch 2: no wire, the room
    assert [c.encoder_counts for c in chans] == [5, 6, 99, 7, 8]  # the camera joint sends nothing
    assert [c.encoder_counts for c in Wiring((0, 1), (1,), has_encoder=False).readings(r, 22.0)] == [0, 99]
