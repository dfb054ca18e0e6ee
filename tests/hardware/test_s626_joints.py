"""The Sensoray 626 driver's joint encoders (a cannula's `[[joint]]` counters, rigs/s626-cannula.toml)
against the fake comedi layer (python3-comedilib is absent here, as in test_s626_driver.py):
armed at open, read every call as signed 24-bit counts into `Reading.joint_counts`, a failed
read latching COMMS with the last counts held, and the rig file's counters reaching the driver."""

from __future__ import annotations

from pathlib import Path

import pytest

from smalab.backend.rigfile import load_rig_file
from smalab.hardware.driver import Fault
from smalab.hardware.s626_config import S626Config, S626Wire
from smalab.hardware.s626_driver import S626Driver
from tests.hardware import fake_comedi as fc
from tests.hardware.fake_comedi import DEVICE as DEV
from tests.hardware.fake_comedi import FakeComedi, FakeInsn

ROOT = Path(__file__).resolve().parents[2]
WIRES = tuple(S626Wire(0.0, 10.0, ssr_channel=i, rtd_channel=i, rtd_range=1) for i in range(4))


def cannula(lib: FakeComedi, joints: tuple[tuple[int, int] | None, ...] = ((5, 0), (5, 1))) -> S626Driver:
    drv = S626Driver(S626Config(wires=WIRES, joint_encoders=joints), lib=lib)
    drv.open()
    return drv


def test_open_arms_each_joints_counter_after_the_wires() -> None:
    lib = FakeComedi()
    cannula(lib)
    assert ("comedi_get_subdevice_type", DEV, 5) in lib.calls
    armed = [c for c in lib.calls if c[0] == "comedi_do_insn" or c[:3] == ("comedi_get_maxdata", DEV, 5)]
    assert armed == [
        ("comedi_get_maxdata", DEV, 5, 0),
        ("comedi_do_insn", DEV, FakeInsn(fc.INSN_CONFIG, 1, [0], 5, fc.cr_pack(0, 0, fc.AREF_OTHER))),
        ("comedi_get_maxdata", DEV, 5, 1),
        ("comedi_do_insn", DEV, FakeInsn(fc.INSN_CONFIG, 1, [0], 5, fc.cr_pack(1, 0, fc.AREF_OTHER))),
    ]
    first_dio = next(i for i, c in enumerate(lib.calls) if c[0] == "comedi_dio_config")
    assert lib.calls.index(armed[-1]) < first_dio  # counters armed before any relay line is set up


@pytest.mark.parametrize(("raw", "counts"), [(114, 114), (0xFFFFFF - 56, -57), (0x800000, -0x800000)])
def test_each_joint_reads_its_counter_as_signed_24_bit_counts(raw: int, counts: int) -> None:
    lib = FakeComedi()
    drv = cannula(lib)
    lib.counter_raw[(5, 1)] = raw
    lib.counter_raw[(5, 0)] = 398
    r = drv.read()
    assert r.joint_counts == (398, counts)
    assert r.encoder_counts is None  # no wire has a strain encoder on this rig
    lib.take()
    drv.read()  # the counters are read on every call (the RTDs only every 10th)
    assert [c for c in lib.take() if c[0] == "comedi_data_read"] == [
        ("comedi_data_read", DEV, 5, 0, 0, fc.AREF_OTHER),
        ("comedi_data_read", DEV, 5, 1, 0, fc.AREF_OTHER),
    ]


def test_a_camera_joint_reads_zero_and_no_joints_read_none() -> None:
    lib = FakeComedi(counter_raw={(5, 2): 11})
    assert cannula(lib, (None, (5, 2))).read().joint_counts == (0, 11)
    assert cannula(FakeComedi(), ()).read().joint_counts is None


def test_a_failed_joint_counter_read_latches_comms_and_holds_the_counts() -> None:
    lib = FakeComedi(counter_raw={(5, 0): 40, (5, 1): -3 & 0xFFFFFF})
    drv = cannula(lib)
    for _ in range(9):
        drv.read()  # past the RTD sweep: the next reads touch only the counters
    lib.counter_raw[(5, 0)] = 41
    lib.fail["comedi_data_read"] = 1
    r = drv.read()
    assert r.joint_counts == (40, -3) and Fault.COMMS in r.faults
    drv.reset_watchdog()
    assert drv.read().joint_counts == (41, -3)


def test_a_failed_joint_counter_configuration_fails_open_in_words() -> None:
    lib = FakeComedi(fail={"comedi_do_insn": 1})
    with pytest.raises(RuntimeError, match="joint 0: configuring counter subdevice 5 channel 0 failed"):
        cannula(lib)


def test_a_counter_used_twice_is_refused() -> None:
    wires = (S626Wire(0.0, 1.0, encoder_channel=1),)
    with pytest.raises(
        ValueError, match="joint 0: encoder counter subdevice 5 channel 1 is already used by wire 0"
    ):
        S626Config(wires=wires, joint_encoders=((5, 1),))
    with pytest.raises(ValueError, match="joint 1: .* already used by joint 0"):
        S626Config(wires=WIRES, joint_encoders=((5, 2), (5, 2)))


def test_the_s626_cannula_rig_file_names_its_joints_counters() -> None:
    spec = load_rig_file(ROOT / "rigs" / "s626-cannula.toml")
    assert spec.s626 is not None
    assert spec.s626.joint_encoders == ((5, 0), (5, 1))
    assert all(w.encoder is None for w in spec.s626.wires)  # has_encoder = false: the joints' only
