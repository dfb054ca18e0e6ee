"""The cannula's drawn geometry (backend/view3d_cannula.py): the tip drawn is kinematics.tip_pose's
for the same angles, segments are straight, each wire sits beside its joint's bend, and the
angles and the tip are read back from a tube's rings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smalab.backend import view3d_cannula as geo
from smalab.backend.planning.kinematics import Cannula, tip_pose

TWO = Cannula(segments_mm=(30.0, 20.0), bend_mm=(21.0, 21.0), ranges_deg=((-35.0, 35.0),) * 2)
FOUR = Cannula(
    segments_mm=(10.0, 0.0, 15.0, 5.0), bend_mm=(21.0, 18.0, 21.0, 12.0), ranges_deg=((-40.0, 40.0),) * 4,
    base_mm=7.0,
)  # fmt: skip
POSES = [[0.0, 0.0], [10.0, -5.0], [35.0, 35.0], [-35.0, 20.0], [1e-14, -12.5]]


@pytest.mark.parametrize("angles", POSES)
def test_the_tip_drawn_is_tip_pose(angles: list[float]) -> None:
    line = geo.centreline(TWO, angles)
    x, y, heading = tip_pose(TWO, angles)
    assert line.tip_mm == pytest.approx((x, y), abs=1e-9)
    assert math.degrees(line.heading[-1]) == pytest.approx(heading, abs=1e-9)


def test_four_joints_with_a_base_and_a_zero_segment() -> None:
    rng = np.random.default_rng(3)
    for q in rng.uniform(-40.0, 40.0, size=(20, 4)):
        assert geo.centreline(FOUR, q).tip_mm == pytest.approx(tip_pose(FOUR, q)[:2], abs=1e-9)
    assert geo.centreline(FOUR, [0.0] * 4).tip_mm == pytest.approx((7.0 + 72.0 + 30.0, 0.0))


def test_the_vectorised_tips_are_tip_pose_row_by_row() -> None:
    q = np.random.default_rng(7).uniform(-35.0, 35.0, size=(50, 2))
    q[0] = 0.0
    tips = geo.tips_mm(TWO, q)
    for row, tip in zip(q, tips, strict=True):
        assert tip == pytest.approx(tip_pose(TWO, row)[:2], abs=1e-9)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        geo.tips_mm(TWO, np.zeros((3, 3)))


def test_each_bend_turns_by_its_angle_over_its_length_and_each_segment_is_straight() -> None:
    line = geo.centreline(TWO, [20.0, -10.0])
    for j, (angle, bend) in enumerate(zip((20.0, -10.0), TWO.bend_mm, strict=True)):
        s, e = line.bend_start[j], line.bend_end[j]
        turn = math.degrees(line.heading[e] - line.heading[s])
        assert turn == pytest.approx(angle)
        arc = np.sum(np.hypot(*np.diff(line.xy[s : e + 1], axis=0).T))
        assert arc == pytest.approx(bend, rel=1e-3)  # the chords of a 24-point arc
        seg = line.xy[e + 1] - line.xy[e]  # the straight segment, along the heading after the bend
        assert np.hypot(*seg) == pytest.approx(TWO.segments_mm[j])
        assert math.atan2(seg[1], seg[0]) == pytest.approx(line.heading[e])


def test_wire_a_is_on_the_inside_of_a_positive_bend() -> None:
    line = geo.centreline(TWO, [30.0, 0.0])
    d = geo.wire_offset_mm(0.5334)
    a, _ = geo.offset(line, 0, d)
    b, _ = geo.offset(line, 0, -d)
    assert d == pytest.approx(geo.BODY_RADIUS_MM + 0.2667)
    assert np.hypot(*(a - line.xy[1:25]).T) == pytest.approx(np.full(24, d))
    # the bend's centre of curvature is on the + (left) side: wire a nearer to it, so shorter
    centre = np.array([0.0, 21.0 / math.radians(30.0)])
    assert np.all(np.hypot(*(a - centre).T) < np.hypot(*(b - centre).T))
    assert np.sum(np.hypot(*np.diff(a, axis=0).T)) < np.sum(np.hypot(*np.diff(b, axis=0).T))


@pytest.mark.parametrize("angles", POSES)
def test_angles_and_tip_read_back_from_the_tube(angles: list[float]) -> None:
    line = geo.centreline(TWO, angles)
    v, faces = geo.tube(line.xy, line.heading, geo.BODY_RADIUS_MM)
    assert v.dtype == np.float32 and v.shape == (len(line.xy) * geo.RING, 3)
    assert faces.max() == len(v) - 1
    assert geo.angles_drawn_deg(v, line) == pytest.approx(angles, abs=1e-3)  # float32 vertices
    assert geo.ring_centre(v, len(line.xy) - 1)[:2] == pytest.approx(tip_pose(TWO, angles)[:2], abs=1e-4)
    # each ring lies in the plane normal to its heading
    for i in (0, 10, len(line.xy) - 1):
        ring = v[i * geo.RING : (i + 1) * geo.RING].astype(np.float64) - geo.ring_centre(v, i)
        tangent = np.array([math.cos(line.heading[i]), math.sin(line.heading[i]), 0.0])
        assert ring @ tangent == pytest.approx(np.zeros(geo.RING), abs=1e-5)
        assert np.linalg.norm(ring, axis=1) == pytest.approx(np.full(geo.RING, geo.BODY_RADIUS_MM), abs=1e-5)


def test_wrong_angle_count_refused() -> None:
    with pytest.raises(ValueError, match="2 joint angles expected"):
        geo.centreline(TWO, [1.0, 2.0, 3.0])
