"""The Sensoray 626 driver against a fake comedi library that records every call."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from smalab.hardware import comedi_bindings
from smalab.hardware.driver import Fault
from smalab.hardware.s626_config import S626Config, S626Wire
from smalab.hardware.s626_driver import S626Driver
from tests.hardware import fake_comedi as fc
from tests.hardware.fake_comedi import DEVICE as DEV
from tests.hardware.fake_comedi import FakeComedi, FakeInsn

ROOT = Path(__file__).resolve().parents[2]
REAL_COMEDI = Path("/usr/lib/python3/dist-packages/comedi/comedi.py")
R5, R10 = fc.S626_AI_RANGES
MAX = 0x3FFF


def config(**kw: Any) -> S626Config:
    wires = (
        S626Wire(offset_C=0.0, slope_C_per_V=20.0, ssr_channel=0, rtd_channel=0, encoder_channel=0),
        S626Wire(offset_C=-10.0, slope_C_per_V=25.0, ssr_channel=1, rtd_channel=1, rtd_range=1),
    )
    return S626Config(wires=kw.pop("wires", wires), **kw)


def opened(**kw: Any) -> tuple[S626Driver, FakeComedi]:
    lib = FakeComedi()
    drv = S626Driver(config(**kw), lib=lib)
    drv.open()
    lib.take()
    return drv, lib


def volts(raw: int, rng: fc.FakeRange) -> float:
    return rng.min + (rng.max - rng.min) * raw / MAX


SWEEP = [
    ("comedi_data_read", DEV, 0, 0, 0, fc.AREF_DIFF),
    ("comedi_to_phys", 0x2000, R5, MAX),
    ("comedi_data_read", DEV, 0, 1, 1, fc.AREF_DIFF),
    ("comedi_to_phys", 0x2000, R10, MAX),
]
COUNTER = [("comedi_data_read", DEV, 5, 0, 0, fc.AREF_OTHER)]
ERRTEXT = [("comedi_errno",), ("comedi_strerror", 5)]


def test_importing_the_module_does_not_import_comedi() -> None:
    code = (
        "import sys, smalab.hardware.s626_driver; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'comedi'))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_open_makes_exactly_these_calls() -> None:
    lib = FakeComedi()
    drv = S626Driver(config(), lib=lib)
    drv.open()
    assert lib.calls == [
        ("comedi_open", "/dev/comedi0"),
        ("comedi_get_driver_name", DEV),
        ("comedi_get_subdevice_type", DEV, 0),
        ("comedi_get_subdevice_type", DEV, 2),
        ("comedi_get_subdevice_type", DEV, 5),
        ("comedi_get_range", DEV, 0, 0, 0),
        ("comedi_get_maxdata", DEV, 0, 0),
        ("comedi_get_maxdata", DEV, 5, 0),
        ("comedi_do_insn", DEV, FakeInsn(fc.INSN_CONFIG, 1, [0], 5, fc.cr_pack(0, 0, fc.AREF_OTHER))),
        ("comedi_get_range", DEV, 0, 1, 1),
        ("comedi_get_maxdata", DEV, 0, 1),
        ("comedi_dio_config", DEV, 2, 0, fc.COMEDI_OUTPUT),
        ("comedi_dio_config", DEV, 2, 1, fc.COMEDI_OUTPUT),
        ("comedi_dio_write", DEV, 2, 0, 0),
        ("comedi_dio_write", DEV, 2, 1, 0),
    ]
    assert (drv.name, drv.n_channels, drv.watchdog_ms) == ("s626", 2, 50.0)


def test_first_read_sweeps_the_rtds_and_converts_volts_to_celsius() -> None:
    drv, lib = opened()
    r = drv.read()
    assert lib.take() == SWEEP + COUNTER
    assert r.conversion == 1
    assert r.T_C == pytest.approx((20.0 * volts(0x2000, R5), -10.0 + 25.0 * volts(0x2000, R10)))
    assert r.encoder_counts == (0, 0)
    assert r.faults == frozenset()
    assert r.T_true_C is None


def test_linear_conversion_uses_offset_and_slope() -> None:
    drv, lib = opened()
    lib.ai_raw[(0, 0)] = 12000
    lib.ai_raw[(0, 1)] = 3000
    r = drv.read()
    assert r.T_C[0] == pytest.approx(0.0 + 20.0 * volts(12000, R5))
    assert r.T_C[1] == pytest.approx(-10.0 + 25.0 * volts(3000, R10))


def test_rtds_are_read_every_nth_call_and_held_in_between() -> None:
    drv, lib = opened(rtd_every_n_reads=3)
    first = drv.read()
    lib.take()
    lib.ai_raw[(0, 0)] = 10000
    for _ in range(2):
        r = drv.read()
        assert lib.take() == COUNTER
        assert (r.conversion, r.T_C) == (1, first.T_C)
    r = drv.read()
    assert lib.take()[0] == ("comedi_data_read", DEV, 0, 0, 0, fc.AREF_DIFF)
    assert r.conversion == 2
    assert r.T_C[0] == pytest.approx(20.0 * volts(10000, R5))


@pytest.mark.parametrize(
    ("raw", "counts"), [(5, 5), (0xFFFFFF, -1), (0x7FFFFF, 0x7FFFFF), (0x800000, -0x800000)]
)
def test_encoder_counts_are_signed_24_bit(raw: int, counts: int) -> None:
    drv, lib = opened()
    lib.counter_raw[(5, 0)] = raw
    assert drv.read().encoder_counts == (counts, 0)


def test_no_encoders_means_no_counter_reads_and_no_counts() -> None:
    wires = (S626Wire(offset_C=0.0, slope_C_per_V=20.0),)
    drv, lib = opened(wires=wires)
    r = drv.read()
    assert lib.take() == SWEEP[:2]
    assert r.encoder_counts is None


def test_write_calls_comedi_only_for_changes() -> None:
    drv, lib = opened()
    drv.write([True, False])
    assert lib.take() == [("comedi_dio_write", DEV, 2, 0, 1)]
    drv.write([True, False])
    assert lib.take() == []
    drv.write([False, True])
    assert lib.take() == [("comedi_dio_write", DEV, 2, 0, 0), ("comedi_dio_write", DEV, 2, 1, 1)]


def test_active_low_relays_are_driven_with_inverted_bits() -> None:
    lib = FakeComedi()
    drv = S626Driver(config(active_high=False), lib=lib)
    drv.open()
    assert lib.take()[-2:] == [("comedi_dio_write", DEV, 2, 0, 1), ("comedi_dio_write", DEV, 2, 1, 1)]
    drv.write([True, False])
    assert lib.take() == [("comedi_dio_write", DEV, 2, 0, 0)]
    drv.close()
    assert lib.take() == [
        ("comedi_dio_write", DEV, 2, 0, 1),
        ("comedi_dio_write", DEV, 2, 1, 1),
        ("comedi_close", DEV),
    ]


def test_close_turns_every_output_off_then_closes() -> None:
    drv, lib = opened()
    drv.write([True, True])
    lib.take()
    drv.close()
    assert lib.take() == [
        ("comedi_dio_write", DEV, 2, 0, 0),
        ("comedi_dio_write", DEV, 2, 1, 0),
        ("comedi_close", DEV),
    ]
    drv.close()
    assert lib.take() == []
    with pytest.raises(RuntimeError, match="not open"):
        drv.read()


def test_close_still_closes_when_an_off_write_fails() -> None:
    drv, lib = opened()
    lib.fail["comedi_dio_write"] = 1
    drv.close()
    assert lib.take() == [
        ("comedi_dio_write", DEV, 2, 0, 0),
        *ERRTEXT,
        ("comedi_dio_write", DEV, 2, 1, 0),
        ("comedi_close", DEV),
    ]


def test_saturation_at_the_top_is_an_open_sensor() -> None:
    drv, lib = opened()
    lib.ai_raw[(0, 0)] = MAX
    r = drv.read()
    assert lib.take()[:2] == [SWEEP[0], SWEEP[2]]  # no conversion of a saturated sample
    assert r.faults == frozenset({Fault.SENSOR_OPEN})
    assert r.T_C[0] == pytest.approx(20.0 * R5.max)


def test_saturation_at_the_bottom_is_a_shorted_sensor() -> None:
    drv, lib = opened()
    lib.ai_raw[(0, 1)] = 0
    r = drv.read()
    assert r.faults == frozenset({Fault.SENSOR_SHORT})
    assert r.T_C[1] == pytest.approx(-10.0 + 25.0 * R10.min)
    lib.ai_raw[(0, 1)] = 0x2000
    for _ in range(10):
        r = drv.read()
    assert r.faults == frozenset()  # the next sweep clears it


def test_a_failed_analog_read_latches_comms_and_holds_the_last_sweep() -> None:
    drv, lib = opened(rtd_every_n_reads=1)
    good = drv.read()
    lib.take()
    lib.fail["comedi_data_read"] = 1
    lib.ai_raw[(0, 1)] = 100
    r = drv.read()
    assert lib.take() == [
        ("comedi_data_read", DEV, 0, 0, 0, fc.AREF_DIFF),
        *ERRTEXT,
        ("comedi_data_read", DEV, 0, 1, 1, fc.AREF_DIFF),
        ("comedi_to_phys", 100, R10, MAX),
        *COUNTER,
    ]
    assert Fault.COMMS in r.faults
    assert (r.T_C, r.conversion) == (good.T_C, good.conversion)
    assert drv.last_error == "comedi_data_read(subdevice 0, channel 0) failed: Input/output error"
    r = drv.read()
    assert r.conversion == good.conversion + 1
    assert r.faults == frozenset({Fault.COMMS})  # latched
    drv.reset_watchdog()
    assert drv.read().faults == frozenset()


def test_a_failed_counter_read_latches_comms() -> None:
    drv, lib = opened()
    drv.read()
    lib.counter_raw[(5, 0)] = 7
    drv.read()
    lib.fail["comedi_data_read"] = 1
    r = drv.read()
    assert r.encoder_counts == (7, 0)
    assert Fault.COMMS in r.faults


def test_a_failed_write_switches_everything_off_and_reports_comms() -> None:
    drv, lib = opened()
    drv.write([False, True])
    lib.take()
    lib.fail["comedi_dio_write"] = 1
    drv.write([True, True])
    assert lib.take() == [
        ("comedi_dio_write", DEV, 2, 0, 1),
        *ERRTEXT,
        ("comedi_dio_write", DEV, 2, 0, 0),
        ("comedi_dio_write", DEV, 2, 1, 0),
    ]
    assert Fault.COMMS in drv.read().faults
    lib.take()
    drv.write([True, True])  # held off while latched
    assert lib.take() == []
    drv.reset_watchdog()
    drv.write([True, True])
    assert lib.take() == [("comedi_dio_write", DEV, 2, 0, 1), ("comedi_dio_write", DEV, 2, 1, 1)]


def test_outputs_left_unknown_are_retried_off_while_latched() -> None:
    drv, lib = opened()
    lib.fail["comedi_dio_write"] = 2
    drv.write([True, False])
    assert lib.take() == [
        ("comedi_dio_write", DEV, 2, 0, 1),
        *ERRTEXT,
        ("comedi_dio_write", DEV, 2, 0, 0),
        ("comedi_dio_write", DEV, 2, 1, 0),
    ]
    drv.write([True, False])
    assert lib.take() == [("comedi_dio_write", DEV, 2, 0, 0)]


def test_an_exception_from_the_bindings_counts_as_a_comms_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    drv, lib = opened()

    def boom(*args: Any) -> int:
        raise SystemError("swig")

    monkeypatch.setattr(lib, "comedi_dio_write", boom)
    drv.write([True, False])
    assert Fault.COMMS in drv.read().faults


def test_write_checks_the_number_of_outputs() -> None:
    drv, _ = opened()
    with pytest.raises(ValueError, match="1 outputs for 2 channels"):
        drv.write([True])


def test_kick_does_nothing_on_the_card() -> None:
    drv, lib = opened()
    drv.kick()
    assert lib.take() == []
    assert "disables it" in (S626Driver.kick.__doc__ or "")


def test_open_fails_clearly_when_the_device_does_not_open() -> None:
    lib = FakeComedi(fail={"comedi_open": 1})
    with pytest.raises(RuntimeError, match=r"comedi_open\('/dev/comedi0'\) failed: Input/output error"):
        S626Driver(config(), lib=lib).open()


def test_open_refuses_another_board_and_releases_it() -> None:
    lib = FakeComedi(driver_name="ni_pcimio")
    drv = S626Driver(config(), lib=lib)
    with pytest.raises(RuntimeError, match="driven by comedi driver 'ni_pcimio', not 's626'"):
        drv.open()
    assert lib.calls[-3:] == [
        ("comedi_dio_write", DEV, 2, 0, 0),
        ("comedi_dio_write", DEV, 2, 1, 0),
        ("comedi_close", DEV),
    ]
    with pytest.raises(RuntimeError, match="not open"):
        drv.write([False, False])


def test_open_checks_the_subdevice_types() -> None:
    wires = (S626Wire(offset_C=0.0, slope_C_per_V=1.0, ssr_subdevice=1),)
    with pytest.raises(RuntimeError, match=r"subdevice 1 has comedi type 2, expected digital I/O \(5\)"):
        S626Driver(config(wires=wires), lib=FakeComedi()).open()


def test_open_reports_a_bad_range() -> None:
    wires = (S626Wire(offset_C=0.0, slope_C_per_V=1.0, rtd_range=2),)
    with pytest.raises(
        RuntimeError, match=r"wire 0: comedi_get_range\(subdevice 0, channel 0, range 2\) failed"
    ):
        S626Driver(config(wires=wires), lib=FakeComedi()).open()


def test_open_reports_a_failed_encoder_configuration() -> None:
    lib = FakeComedi(fail={"comedi_do_insn": 1})
    with pytest.raises(RuntimeError, match="configuring counter subdevice 5 channel 0 failed"):
        S626Driver(config(), lib=lib).open()
    assert lib.calls[-1] == ("comedi_close", DEV)


def test_missing_bindings_raise_a_helpful_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "comedi", None)
    monkeypatch.setitem(sys.modules, "comedi.comedi", None)
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setattr(comedi_bindings, "DIST_PACKAGES", "/nonexistent/dist-packages")
    with pytest.raises(RuntimeError, match="python3-comedilib") as err:
        S626Driver(config()).open()
    assert "/nonexistent/dist-packages" in str(err.value)
    assert sys.path[-1] == "/nonexistent/dist-packages"  # tried once


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: S626Config(wires=()), "wires must be a non-empty tuple"),
        (lambda: config(device=""), "device must be a non-empty path"),
        (lambda: config(active_high=1), "active_high must be True or False"),
        (lambda: config(rtd_every_n_reads=0), "rtd_every_n_reads must be an integer >= 1"),
        (lambda: S626Config(wires=("x",)), "wire 0: expected an S626Wire, got str"),  # type: ignore[arg-type]
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0, ssr_channel=-1),)),
            "wire 0: ssr_channel must be an integer >= 0, got -1",
        ),
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0, rtd_aref=7),)),
            r"wire 0: rtd_aref must be one of \(0, 1, 2, 3\)",
        ),
        (
            lambda: S626Config(wires=(S626Wire(math.nan, 1.0),)),
            "wire 0: offset_C must be a finite number, got nan",
        ),
        (lambda: S626Config(wires=(S626Wire(0.0, 0.0),)), "wire 0: slope_C_per_V must not be 0"),
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0, encoder_subdevice=5),)),
            "wire 0: encoder_subdevice is set but encoder_channel is None",
        ),
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0), S626Wire(0.0, 1.0, rtd_channel=1))),
            "wire 1: SSR output subdevice 2 channel 0 is already used by wire 0",
        ),
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0), S626Wire(0.0, 1.0, ssr_channel=1))),
            "wire 1: RTD input subdevice 0 channel 0 is already used by wire 0",
        ),
        (
            lambda: S626Config(
                wires=(
                    S626Wire(0.0, 1.0, encoder_channel=2),
                    S626Wire(0.0, 1.0, ssr_channel=1, rtd_channel=1, encoder_channel=2),
                )
            ),
            "wire 1: encoder counter subdevice 5 channel 2 is already used by wire 0",
        ),
        (
            lambda: S626Config(wires=(S626Wire(0.0, 1.0, rtd_subdevice=2, ssr_channel=3),)),
            "subdevice 2 is used both for SSR outputs and for inputs",
        ),
    ],
)
def test_config_validation_messages(make: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make()


def test_config_accepts_a_list_of_wires() -> None:
    cfg = S626Config(wires=[S626Wire(0.0, 1.0)])  # type: ignore[arg-type]
    assert isinstance(cfg.wires, tuple)


_REAL_DUMP = """
import inspect, json, sys
sys.path.append('/usr/lib/python3/dist-packages')
from comedi import comedi as c
from tests.hardware import fake_comedi as fc
sig = {n: list(inspect.signature(getattr(c, n)).parameters) for n in fc.USED}
names = [k for k in vars(fc) if k.isupper() and k.startswith(('COMEDI_', 'AREF_', 'INSN_', 'UNIT_'))]
const = {k: getattr(c, k) for k in names}
print(json.dumps({"sig": sig, "const": const}))
"""


@pytest.mark.skipif(not REAL_COMEDI.exists(), reason="python3-comedilib is not installed")
def test_the_fake_matches_the_real_bindings() -> None:
    import inspect

    out = subprocess.run(
        [sys.executable, "-c", _REAL_DUMP], cwd=ROOT, capture_output=True, text=True, check=True
    )
    real = json.loads(out.stdout)
    fake = FakeComedi()
    for name, params in real["sig"].items():
        assert list(inspect.signature(getattr(fake, name)).parameters) == params, name
    for name, value in real["const"].items():
        assert getattr(fc, name) == value, name


@pytest.mark.skipif(not REAL_COMEDI.exists(), reason="python3-comedilib is not installed")
def test_the_real_bindings_load_from_the_venv_and_report_a_missing_card() -> None:
    code = (
        "from smalab.hardware.s626_config import S626Config, S626Wire\n"
        "from smalab.hardware.s626_driver import S626Driver\n"
        "cfg = S626Config(wires=(S626Wire(0.0, 1.0),), device='/dev/comedi-absent')\n"
        "try:\n"
        "    S626Driver(cfg).open()\n"
        "except RuntimeError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.startswith("comedi_open('/dev/comedi-absent') failed: ")
