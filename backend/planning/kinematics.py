"""The cannula's planar kinematics: K joints (1-4) in series, and least-squares IK for a tip path.

Each joint is its wires' bending section: an arc of length l_j (the wires'
length, 21 mm with Table 1's wire) whose curvature is phi_j / l_j (the wires
are clamped tangentially, sim/joint_model.py), followed by a straight segment
of length L_j. The base points along +x from the origin; angles positive
counter-clockwise (toward each joint's wire a). Lengths in mm, angles in deg.

Inverse kinematics: scipy.optimize.least_squares with the joints' ranges as
bounds, waypoint after waypoint, each warm-started from the last solution (so
a redundant cannula moves smoothly). A waypoint the tip cannot reach within
`tol_mm` is refused in words with the nearest reachable point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

Array = NDArray[np.float64]
MAX_JOINTS = 4


class Unreachable(ValueError):
    """A tip waypoint outside the cannula's reach; the message names it and the nearest point."""


@dataclass(frozen=True)
class Cannula:
    segments_mm: tuple[float, ...]  # straight segment after each joint, mm
    bend_mm: tuple[float, ...]  # each joint's bending (wire) length, mm
    ranges_deg: tuple[tuple[float, float], ...]  # each joint's (lowest, highest) angle, deg
    base_mm: float = 0.0  # straight length before the first joint, mm

    def __post_init__(self) -> None:
        k = len(self.segments_mm)
        if not 1 <= k <= MAX_JOINTS:
            raise ValueError(f"a cannula has 1 to {MAX_JOINTS} joints, got {k}")
        if len(self.bend_mm) != k or len(self.ranges_deg) != k:
            raise ValueError("segments_mm, bend_mm and ranges_deg need one entry per joint")
        if any(not (math.isfinite(v) and v >= 0) for v in (*self.segments_mm, self.base_mm)):
            raise ValueError("segment lengths must be finite and >= 0 mm")
        if any(not (math.isfinite(v) and v > 0) for v in self.bend_mm):
            raise ValueError("bending lengths must be finite and > 0 mm")
        if any(not lo < hi for lo, hi in self.ranges_deg):
            raise ValueError("each joint's range must have lowest < highest")

    @property
    def n_joints(self) -> int:
        return len(self.segments_mm)


def tip_pose(c: Cannula, angles_deg: Array | list[float]) -> tuple[float, float, float]:
    """(x mm, y mm, heading deg) of the tip for the joint angles."""
    q = np.radians(np.asarray(angles_deg, dtype=np.float64))
    if q.shape != (c.n_joints,):
        raise ValueError(f"{c.n_joints} joint angles expected, got {q.shape}")
    x, y, th = c.base_mm, 0.0, 0.0
    for phi, bend, seg in zip(q, c.bend_mm, c.segments_mm, strict=True):
        if abs(phi) > 1e-12:  # the arc of constant curvature phi / l
            r = bend / phi
            x += r * (math.sin(th + phi) - math.sin(th))
            y += r * (math.cos(th) - math.cos(th + phi))
        else:
            x += bend * math.cos(th)
            y += bend * math.sin(th)
        th += phi
        x += seg * math.cos(th)
        y += seg * math.sin(th)
    return x, y, math.degrees(th)


def tip_xy(c: Cannula, angles_deg: Array | list[float]) -> Array:
    x, y, _ = tip_pose(c, angles_deg)
    return np.array([x, y])


def _miss(q: Array, c: Cannula, goal: Array) -> Array:
    return tip_xy(c, q) - goal


def solve_ik(
    c: Cannula, target_mm: tuple[float, float], start_deg: Array | None = None, tol_mm: float = 0.05
) -> Array:
    """Joint angles (deg) within the ranges that put the tip at target (raises Unreachable)."""
    lo = np.array([r[0] for r in c.ranges_deg])
    hi = np.array([r[1] for r in c.ranges_deg])
    x0 = np.clip(start_deg if start_deg is not None else 0.5 * (lo + hi), lo, hi)
    goal = np.asarray(target_mm, dtype=np.float64)
    best = None
    # A warm start first; if it stalls against a bound, a few spread starts.
    starts = [x0, *(lo + (hi - lo) * f for f in (0.25, 0.75, 0.1, 0.9))]
    for s in starts:
        res = least_squares(_miss, s, args=(c, goal), bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if best is None or res.cost < best.cost:
            best = res
        if math.sqrt(2.0 * best.cost) <= tol_mm:
            return np.asarray(best.x)
    assert best is not None
    near = tip_xy(c, best.x)
    miss = float(np.hypot(*(near - goal)))
    raise Unreachable(
        f"the tip cannot reach ({goal[0]:.2f}, {goal[1]:.2f}) mm within the joints' ranges: "
        f"the nearest it gets is ({near[0]:.2f}, {near[1]:.2f}) mm, {miss:.2f} mm away"
    )


def solve_path(
    c: Cannula, t_s: list[float], points_mm: list[tuple[float, float]], tol_mm: float = 0.05
) -> Array:
    """Joint angles (n, K) deg for each waypoint, warm-started one from the last (raises Unreachable)."""
    if len(t_s) != len(points_mm) or not t_s:
        raise ValueError("one time per waypoint, at least one waypoint")
    out = []
    prev: Array | None = None
    for i, (t, p) in enumerate(zip(t_s, points_mm, strict=True)):
        try:
            prev = solve_ik(c, p, prev, tol_mm)
        except Unreachable as exc:
            raise Unreachable(f"waypoint {i} at t = {t:.1f} s: {exc}") from None
        out.append(prev)
    return np.array(out)


def joint_tables(
    c: Cannula, t_s: list[float], points_mm: list[tuple[float, float]], sample_s: float = 2.0
) -> dict[str, object]:
    """A tip path as the planner's input: {"joints": [one angle_deg table per joint]}."""
    q = solve_path(c, t_s, points_mm)
    return {
        "joints": [
            {
                "kind": "table",
                "variable": "angle_deg",
                "joint": j,
                "t_s": list(map(float, t_s)),
                "values": [float(v) for v in q[:, j]],
                "sample_s": sample_s,
            }
            for j in range(c.n_joints)
        ]
    }
