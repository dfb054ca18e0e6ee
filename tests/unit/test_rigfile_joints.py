"""The cannula in the rig file (issue 11 §4): [[joint]] sections load, reach the
planner and the kinematics, and wrong ones are refused naming the line and the field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from smalab.backend.planning.angle_trajectory import parse_angle_json
from smalab.backend.planning.kinematics import tip_pose
from smalab.backend.planning.period_fit import plan_joints
from smalab.backend.rigfile import RigFileError, load_rig_file, parse_rig_file
from smalab.backend.rigfile_joints import all_wires_in_joints, cannula_of

RIGS = Path(__file__).parents[2] / "rigs"

FOUR_WIRES = "".join(f"[[wires]]\nchannel = {k}\n" for k in range(4))


def joint(wires: str, *, segment: str = "10.0", extra: str = "") -> str:
    return (
        f'[[joint]]\nwires = {wires}\nsegment_mm = {segment}\nsensor = "encoder"\n'
        f"encoder_channel = 0\ncounts_per_deg = 11.4\n{extra}"
    )


@pytest.mark.parametrize("path", sorted(RIGS.glob("*.toml")), ids=lambda p: p.name)
def test_every_rig_in_rigs_loads(path: Path) -> None:
    spec = load_rig_file(path)
    assert spec.rig.n_wires == len(spec.file.wires)


@pytest.mark.parametrize("name", ["sim-cannula.toml", "s626-cannula.toml", "serial-cannula.toml"])
def test_the_cannula_rigs_reach_the_planner_and_the_kinematics(name: str) -> None:
    spec = load_rig_file(RIGS / name)
    c = cannula_of(spec.file)
    assert c is not None and all_wires_in_joints(spec.file)
    assert c.pairs == ((0, 1), (2, 3)) and c.names == ("proximal", "distal")
    assert c.cannula.segments_mm == (30.0, 20.0) and c.cannula.bend_mm == pytest.approx((21.0, 21.0))
    assert [s.channel for s in c.sensors] == [0, 1]
    assert c.sensors[0].counts_per_deg == pytest.approx(4096 / 360, rel=1e-6)
    # The straight cannula's tip: both bending sections (21 mm) and both segments.
    assert tip_pose(c.cannula, [0.0, 0.0])[:2] == pytest.approx((92.0, 0.0))
    trajs = parse_angle_json(
        {
            "joints": [
                {
                    "kind": "steps",
                    "variable": "angle_deg",
                    "joint": 0,
                    "steps": [{"angle_deg": 10.0, "hold_s": 40.0}],
                },
                {
                    "kind": "steps",
                    "variable": "angle_deg",
                    "joint": 1,
                    "steps": [{"angle_deg": 0.0, "hold_s": 40.0}],
                },
            ]
        }
    )
    plans = plan_joints(trajs, list(c.joints), c.plant, c.period_ms)
    assert [p.min_switches for p in plans] == [0, 0]
    if spec.driver == "s626":
        assert spec.s626 is not None and [w.rtd_channel for w in spec.s626.wires] == [0, 1, 2, 3]
        assert [w.ssr_channel for w in spec.s626.wires] == [0, 1, 2, 3]


def test_a_rig_without_joints_is_todays_rig() -> None:
    spec = load_rig_file(RIGS / "sim.toml")
    assert spec.file.joint == [] and cannula_of(spec.file) is None
    assert not all_wires_in_joints(spec.file)


def test_a_camera_joint_needs_no_encoder() -> None:
    f = parse_rig_file(
        FOUR_WIRES + '[[joint]]\nwires = [1, 0]\nsegment_mm = 5\nsensor = "camera"\n', "r.toml"
    )
    c = cannula_of(f)
    assert c is not None and c.sensors[0].kind == "camera" and c.pairs == ((1, 0),)
    assert not all_wires_in_joints(f)  # wires 2 and 3 have no antagonist


EIGHT_WIRES = "".join(f"[[wires]]\nchannel = {k}\n" for k in range(8))
FIVE = (
    EIGHT_WIRES
    + "".join(joint(f"[{2 * k}, {2 * k + 1}]").replace("channel = 0", f"channel = {k}") for k in range(4))
    + '[[joint]]\nwires = [0, 1]\nsegment_mm = 1\nsensor = "camera"\n'
)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # a wire in two joints: the second joint's wires
        (
            FOUR_WIRES + joint("[0, 1]") + joint("[1, 2]").replace("channel = 0", "channel = 1"),
            "line 16, joint[1].wires: wire 1 is already in joint 0",
        ),
        # an unknown wire
        (
            FOUR_WIRES + joint("[0, 4]"),
            "line 10, joint[0].wires: wire 4 is not one of the rig's wires (0 to 3",
        ),
        # 5 joints: the fifth (its header)
        (FIVE, "line 41, joint[4]: a cannula has 1 to 4 joints; this file has 5"),
        # a negative length
        (
            FOUR_WIRES + joint("[0, 1]", segment="-3.0"),
            "line 11, joint[0].segment_mm: Input should be greater than or equal to 0",
        ),
        (FOUR_WIRES + joint("[0, 0]"), "line 10, joint[0].wires: a joint's two wires must differ"),
        (
            FOUR_WIRES + joint("[0, 1]", extra="range_deg = [10, -10]\n"),
            "line 15, joint[0].range_deg: the lowest angle",
        ),
        (
            FOUR_WIRES + joint("[0, 1]", extra="range_deg = [-50, 40]\n"),
            "line 15, joint[0].range_deg: [-50.0, 40.0] is beyond what the wires can bend: -43.9 to 43.9°",
        ),
        (
            FOUR_WIRES
            + '[[joint]]\nwires = [0, 1]\nsegment_mm = 1\nsensor = "encoder"\nencoder_channel = 2\n',
            'line 9, joint[0].counts_per_deg: sensor "encoder" needs counts_per_deg',
        ),
        (
            FOUR_WIRES + '[[joint]]\nwires = [0, 1]\nsegment_mm = 1\nsensor = "camera"\ncounts_per_deg = 3\n',
            'line 13, joint[0].counts_per_deg: counts_per_deg is for sensor "encoder"',
        ),
        (
            FOUR_WIRES + joint("[0, 1]") + joint("[2, 3]"),
            "line 19, joint[1].encoder_channel: counter 0 is already joint 0's encoder",
        ),
        (FOUR_WIRES + joint("[0, 1]", extra="angle = 3\n"), "line 15, joint[0].angle: Extra inputs"),
        # a bool or a float is no wire index (TOML's true was wire 1)
        (FOUR_WIRES + joint("[true, 1]"), "line 10, joint[0].wires[0]: Input should be a valid integer"),
        (FOUR_WIRES + joint("[2.0, 3]"), "line 10, joint[0].wires[0]: Input should be a valid integer"),
        # two joints of one name (an empty name is "joint k")
        (
            FOUR_WIRES
            + joint("[0, 1]", extra='name = "p"\n')
            + joint("[2, 3]", extra='name = "p"\n').replace("channel = 0", "channel = 1"),
            "joint[1].name: joint name 'p' is already joint 0's",
        ),
    ],
)
def test_a_wrong_joint_names_the_line_and_the_field(text: str, message: str) -> None:
    with pytest.raises(RigFileError, match="^r.toml ") as err:
        parse_rig_file(text, "r.toml")
    assert message in str(err.value)


def test_the_geometric_range_is_the_joint_models() -> None:
    # ±l/(2 r0) rad with the mount at 0.5 (docs/joints.md): 2.1 / (2 * 1.37) rad = 43.9°
    assert math.degrees(2.1 / (2 * 1.37)) == pytest.approx(43.91, abs=0.01)
