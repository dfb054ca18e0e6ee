"""The cannula's planar kinematics and least-squares IK (backend/planning/kinematics.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smalab.backend.planning.angle_trajectory import parse_angle_json
from smalab.backend.planning.kinematics import Cannula, Unreachable, joint_tables, solve_ik, tip_pose

TWO = Cannula(segments_mm=(30.0, 20.0), bend_mm=(21.0, 21.0), ranges_deg=((-37.0, 37.0), (-37.0, 37.0)))


def test_straight_cannula_points_along_x() -> None:
    x, y, th = tip_pose(TWO, [0.0, 0.0])
    assert (x, y, th) == pytest.approx((92.0, 0.0, 0.0))


def test_one_joint_arc_by_hand() -> None:
    c = Cannula(segments_mm=(10.0,), bend_mm=(21.0,), ranges_deg=((-40.0, 40.0),))
    phi = math.radians(30.0)
    r = 21.0 / phi
    x, y, th = tip_pose(c, [30.0])
    assert x == pytest.approx(r * math.sin(phi) + 10.0 * math.cos(phi))
    assert y == pytest.approx(r * (1 - math.cos(phi)) + 10.0 * math.sin(phi))
    assert th == pytest.approx(30.0)


def test_ik_recovers_a_reachable_pose_within_the_ranges() -> None:
    for q in ([10.0, -20.0], [30.0, 15.0], [-35.0, 5.0]):
        target = tip_pose(TWO, q)[:2]
        got = solve_ik(TWO, target)
        assert np.hypot(*(np.array(tip_pose(TWO, got)[:2]) - target)) < 0.05
        assert all(lo <= v <= hi for v, (lo, hi) in zip(got, TWO.ranges_deg, strict=True))


def test_unreachable_point_is_refused_in_words() -> None:
    with pytest.raises(Unreachable, match=r"cannot reach \(0.00, 80.00\) mm .*nearest it gets is"):
        solve_ik(TWO, (0.0, 80.0))
    with pytest.raises(Unreachable, match="waypoint 1 at t = 10.0 s"):
        joint_tables(TWO, [0.0, 10.0], [(92.0, 0.0), (200.0, 0.0)])


def test_a_tip_path_becomes_the_planners_joint_tables() -> None:
    pts = [tip_pose(TWO, [a, a / 2])[:2] for a in np.linspace(0.0, 30.0, 7)]
    data = joint_tables(TWO, [float(t) for t in np.linspace(0, 60, 7)], pts)
    trajs = parse_angle_json(data)
    assert [t.joint for t in trajs] == [0, 1]
    assert trajs[0].values[-1] == pytest.approx(30.0, abs=0.05)  # type: ignore[union-attr]
    assert trajs[1].values[-1] == pytest.approx(15.0, abs=0.05)  # type: ignore[union-attr]


def test_bad_cannula_refused() -> None:
    with pytest.raises(ValueError, match="1 to 4 joints"):
        Cannula(segments_mm=(1.0,) * 5, bend_mm=(1.0,) * 5, ranges_deg=((-1.0, 1.0),) * 5)
