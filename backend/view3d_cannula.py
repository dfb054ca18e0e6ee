"""The cannula's shape for the 3D view (issue 11 §5): pure geometry, in mm, in the bending plane.

The same chain as `planning/kinematics.py`'s `tip_pose`: the base points along +x from the
origin (a straight `base_mm` first); each joint is its wires' bending section, an arc of length
l_j whose heading turns by the joint angle phi_j at a constant rate (curvature phi_j / l_j),
then its straight segment L_j. Angles are positive counter-clockwise, toward each joint's
wire a, which is drawn on the inside (left) of a positive bend and wire b on the outside.

**choice** (drawing only; the kinematics does not depend on it): the tube is drawn with a
radius of `BODY_RADIUS_MM` and each wire beside it, its centre `BODY_RADIUS_MM` + the wire's
radius from the centreline, as an offset curve of the bend (same turn, same length within a
wire diameter over 21 mm).

A centreline is a polyline with each point's heading (rad): the tube's rings are normal to the
heading, so a straight segment is exactly straight and its direction is the heading read back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smalab.backend.planning.kinematics import Cannula

Array = NDArray[np.float64]

BEND_POINTS = 24  # points along each joint's bending arc
BODY_RADIUS_MM = 1.0  # the drawn tube's radius, mm (choice: drawing only)
RING = 12  # vertices around a tube


@dataclass(frozen=True)
class Centreline:
    """The cannula's centreline: points (n, 2) mm, headings (n,) rad, and where each joint's
    bend starts and ends (indices into the points; the segment after joint j ends at
    `bend_end[j] + 1`)."""

    xy: Array
    heading: Array
    bend_start: tuple[int, ...]
    bend_end: tuple[int, ...]

    @property
    def tip_mm(self) -> tuple[float, float]:
        return float(self.xy[-1, 0]), float(self.xy[-1, 1])


def _arc(x0: float, y0: float, th0: float, phi: float, bend: float, n: int) -> tuple[Array, Array]:
    """n points of the arc from (x0, y0) heading th0 turning by phi (rad) over length bend (mm),
    from its start to its end (both included)."""
    s = np.linspace(0.0, bend, n)
    th = th0 + phi * s / bend
    if abs(phi) > 1e-12:
        r = bend / phi  # as kinematics.tip_pose
        x = x0 + r * (np.sin(th) - math.sin(th0))
        y = y0 + r * (math.cos(th0) - np.cos(th))
    else:
        x = x0 + s * math.cos(th0)
        y = y0 + s * math.sin(th0)
    return np.column_stack([x, y]), th


def centreline(c: Cannula, angles_deg: Array | list[float], n_bend: int = BEND_POINTS) -> Centreline:
    """The centreline for the joint angles (deg): the base's start, then per joint its arc and
    the end of its straight segment."""
    q = np.radians(np.asarray(angles_deg, dtype=np.float64))
    if q.shape != (c.n_joints,):
        raise ValueError(f"{c.n_joints} joint angles expected, got {q.shape}")
    pts: list[Array] = [np.array([[0.0, 0.0]])]
    hd: list[Array] = [np.zeros(1)]
    x, y, th = c.base_mm, 0.0, 0.0
    starts, ends = [], []
    n = 1
    for phi, bend, seg in zip(q, c.bend_mm, c.segments_mm, strict=True):
        xy, heading = _arc(x, y, th, float(phi), bend, n_bend)
        pts.append(xy)
        hd.append(heading)
        starts.append(n)
        n += n_bend
        ends.append(n - 1)
        x, y = float(xy[-1, 0]), float(xy[-1, 1])
        th += float(phi)
        x += seg * math.cos(th)
        y += seg * math.sin(th)
        pts.append(np.array([[x, y]]))
        hd.append(np.array([th]))
        n += 1
    return Centreline(np.concatenate(pts), np.concatenate(hd), tuple(starts), tuple(ends))


def offset(line: Centreline, j: int, side: float) -> tuple[Array, Array]:
    """Joint j's bend, offset by `side` mm to the left of the heading (+: wire a's side)."""
    sl = slice(line.bend_start[j], line.bend_end[j] + 1)
    th = line.heading[sl]
    normal = np.column_stack([-np.sin(th), np.cos(th)])
    return line.xy[sl] + side * normal, th


def wire_offset_mm(wire_d_mm: float) -> float:
    """How far each wire's centre is drawn from the cannula's centreline, mm."""
    return BODY_RADIUS_MM + wire_d_mm / 2.0


def tips_mm(c: Cannula, angles_deg: Array) -> Array:
    """The tip (x, y) mm for each row of joint angles (n, K) deg: `kinematics.tip_pose`, vectorised."""
    q = np.radians(np.asarray(angles_deg, dtype=np.float64))
    if q.ndim != 2 or q.shape[1] != c.n_joints:
        raise ValueError(f"angles of shape (n, {c.n_joints}) expected, got {q.shape}")
    n = q.shape[0]
    x, y, th = np.full(n, c.base_mm), np.zeros(n), np.zeros(n)
    for j, (bend, seg) in enumerate(zip(c.bend_mm, c.segments_mm, strict=True)):
        phi = q[:, j]
        bent = np.abs(phi) > 1e-12
        safe = np.where(bent, phi, 1.0)
        r = bend / safe
        x = x + np.where(bent, r * (np.sin(th + phi) - np.sin(th)), bend * np.cos(th))
        y = y + np.where(bent, r * (np.cos(th) - np.cos(th + phi)), bend * np.sin(th))
        th = th + phi
        x = x + seg * np.cos(th)
        y = y + seg * np.sin(th)
    return np.column_stack([x, y])


_FACES: dict[int, NDArray[np.uint32]] = {}


def _faces(n: int) -> NDArray[np.uint32]:
    """The triangles of a tube of n rings of RING vertices."""
    if n not in _FACES:
        i = np.arange(n - 1)[:, None] * RING
        j = np.arange(RING)[None, :]
        a, b = i + j, i + (j + 1) % RING
        c, d = a + RING, b + RING
        tri = np.stack([np.stack([a, c, b], -1), np.stack([b, c, d], -1)], axis=2)
        _FACES[n] = tri.reshape(-1, 3).astype(np.uint32)
    return _FACES[n]


def tube(
    xy: Array, heading: Array, radius_mm: float, z_mm: float = 0.0
) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A tube around a planar polyline: vertices (n*RING, 3) and faces. Ring i's vertex 0 sits
    at the point's left normal (-sin th, cos th) * radius, so the heading is read back from it
    (`heading_of_ring`)."""
    n = len(xy)
    normal = np.column_stack([-np.sin(heading), np.cos(heading), np.zeros(n)])
    phi = np.linspace(0.0, 2 * math.pi, RING, endpoint=False)
    centre = np.column_stack([xy, np.full(n, z_mm)])
    ring = np.cos(phi)[None, :, None] * normal[:, None, :]
    ring = ring + np.sin(phi)[None, :, None] * np.array([0.0, 0.0, 1.0])[None, None, :]
    verts = centre[:, None, :] + radius_mm * ring
    return verts.reshape(-1, 3).astype(np.float32), _faces(n)


def ring_centre(vertices: NDArray[np.float32], i: int) -> Array:
    """The centre of ring i of a tube's vertices (mm)."""
    centre: Array = np.asarray(vertices[i * RING : (i + 1) * RING], dtype=np.float64).mean(axis=0)
    return centre


def heading_of_ring(vertices: NDArray[np.float32], i: int) -> float:
    """The heading (rad) at ring i, read back from its vertex 0 (the left normal)."""
    v = np.asarray(vertices[i * RING], dtype=np.float64) - ring_centre(vertices, i)
    return math.atan2(-float(v[0]), float(v[1]))


def angles_drawn_deg(vertices: NDArray[np.float32], line: Centreline) -> list[float]:
    """Each joint's angle (deg) as drawn: the heading after its bend less the heading before it,
    read back from the tube's rings."""
    out = []
    for s, e in zip(line.bend_start, line.bend_end, strict=True):
        turn = heading_of_ring(vertices, e) - heading_of_ring(vertices, s)
        out.append(math.degrees(math.remainder(turn, 2 * math.pi)))
    return out
