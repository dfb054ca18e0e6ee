"""Rig files: the examples load, wrong files name the line and the field, and
`smalab serve --rig FILE` refuses a wrong one before anything starts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from smalab.backend.rigfile import RigFileError, builtin_rig, load_rig_file, parse_rig_file
from smalab.backend.settings import Settings

RIGS = Path(__file__).parents[2] / "rigs"


@pytest.mark.parametrize("name", ["sim.toml", "sim-warm-room.toml", "serial-board.toml", "s626.toml"])
def test_the_examples_load(name: str) -> None:
    spec = load_rig_file(RIGS / name)
    assert spec.source.endswith(name) and spec.name
    assert spec.rig.n_wires == len(spec.file.wires)
    if spec.driver == "serial":
        assert spec.serial is not None and spec.serial.channels == (0, 1) and spec.serial.armed
    if spec.driver == "s626":
        assert spec.s626 is not None and spec.s626.wires[0].rtd_channel == 0


def test_the_sim_example_is_the_built_in_rig() -> None:
    file_spec = load_rig_file(RIGS / "sim.toml")
    built = builtin_rig("sim")
    assert file_spec.rig == built.rig and file_spec.plant == built.plant
    assert file_spec.model_wire == built.model_wire


def test_the_warm_room_differs_from_what_the_controller_assumes() -> None:
    spec = load_rig_file(RIGS / "sim-warm-room.toml")
    assert (spec.rig.ambient_C, spec.rig.thermal.a2_per_s) == (30.0, 0.06)
    assert (spec.plant.ambient_C, spec.plant.thermal.a2_per_s) == (22.0, 0.047)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('name = "x"\n[thermal]\na2_per_s = -1\n', "line 3, thermal.a2_per_s: Input should be greater"),
        ("[[wires]]\nchannel = 0\n[[wires]]\nchannel = 1\nfoo = 1\n", "line 5, wires[1].foo: Extra inputs"),
        ('[[wires]]\nchannel = 0\n[[wires]]\nchannel = "a"\n', "line 4, wires[1].channel: Input should be"),
        ('driver = "dac"\n', 'line 1, driver: no driver "dac" is installed; installed drivers: s626, serial'),
        ('driver = "serial"\n', 'driver "serial" needs a [serial] section'),
        ("\n[wire]\nA_s_C = 70\n", "line 2, wire: A_f_C (64.5) must be above A_s_C (70.0)"),
        ("name = \n", "not valid TOML"),
        ('driver = "sim"\n[serial]\ndevice = "/dev/x"\n', 'a [serial] section is for driver "serial"'),
        ("[limits]\n\nmax_temperature_C = 400\n", "line 3, limits.max_temperature_C"),
    ],
)
def test_a_wrong_file_names_the_line_and_the_field(text: str, message: str) -> None:
    with pytest.raises(RigFileError, match="^r.toml[ :]") as err:
        parse_rig_file(text, "r.toml")
    assert message in str(err.value)


def test_settings_take_the_files_limits_and_period(tmp_path: Path) -> None:
    f = tmp_path / "rig.toml"
    f.write_text('name = "slow"\nperiod_ms = 100\n[limits]\nmax_temperature_C = 70\n[sim]\nspeed = 4\n')
    spec, s = Settings(rig=str(f)).rig_spec()
    assert (s.period_ms, s.max_temperature_C, s.sim_speed, spec.name) == (100.0, 70.0, 4.0, "slow")
    _, s = Settings(rig=str(f), sim_speed=2.0).rig_spec()
    assert s.sim_speed == 2.0  # the command line wins


def test_a_real_rig_refuses_sim_speed() -> None:
    with pytest.raises(RigFileError, match="real time"):
        Settings(rig="serial", device="/dev/ttyACM0", sim_speed=5.0).rig_spec()
    with pytest.raises(RigFileError, match="needs --device"):
        Settings(rig="serial").rig_spec()


def test_serve_refuses_a_wrong_rig_file_in_words(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('name = "b"\n[[wires]]\nchannel = 9\n')
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "smalab.backend.cli",
            "serve",
            "--rig",
            str(f),
            "--storage",
            str(tmp_path / "d"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert f"{f} line 3, wires[0].channel: Input should be less than or equal to 7" in r.stderr
    assert not (tmp_path / "d").exists()  # nothing started, nothing written


def test_settings_and_the_file_never_silently_disagree(tmp_path: Path) -> None:
    bare = tmp_path / "bare.toml"
    bare.write_text('name = "bare"\n[[wires]]\nchannel = 0\n')
    spec, s = Settings(rig=str(bare), max_temperature_C=70.0).rig_spec()
    assert s.max_temperature_C == 70.0 and spec.file.limits.max_temperature_C == 70.0  # the file left it
    strict = tmp_path / "strict.toml"
    strict.write_text('name = "strict"\n[limits]\nmax_temperature_C = 80\n[[wires]]\nchannel = 0\n')
    with pytest.raises(RigFileError, match=r"max_temperature_C 70 disagrees with the rig file .*\(80\)"):
        Settings(rig=str(strict), max_temperature_C=70.0).rig_spec()
    with pytest.raises(RigFileError, match="n_wires 2 disagrees with the rig file"):
        Settings(rig=str(bare), n_wires=2).rig_spec()
    odd = tmp_path / "odd.toml"
    odd.write_text('name = "odd"\nperiod_ms = 201\n[[wires]]\nchannel = 0\n')
    with pytest.raises(RigFileError, match="not a whole number of ticks"):
        Settings(rig=str(odd)).rig_spec()


def test_dotted_keys_and_inline_tables_keep_their_line() -> None:
    with pytest.raises(RigFileError, match="line 2, thermal.a2_per_s"):
        parse_rig_file('name = "x"\nthermal.a2_per_s = -1\n', "r.toml")
    with pytest.raises(RigFileError, match="line 4, sim.thermal.a2_per_s"):
        parse_rig_file("[[wires]]\nchannel = 0\n[sim]\nthermal = { a2_per_s = -1 }\n", "r.toml")


def test_an_s626_wire_without_an_encoder_is_fine() -> None:
    from smalab.backend.rigfile import resolve

    f = parse_rig_file('driver = "s626"\n[s626]\n[[wires]]\nchannel = 0\nai_channel = 3\n', "r.toml")
    wire = resolve(f).s626.wires[0]  # type: ignore[union-attr]
    assert wire.encoder_channel is None and wire.encoder_subdevice is None and wire.rtd_channel == 3
