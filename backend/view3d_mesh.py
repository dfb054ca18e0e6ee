"""A wire's tube for the 3D view: the arc of Eq. 2 it bends to, the tube's mesh around it
(mm) and its colour by temperature."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

RING = 12  # vertices around the tube
SEGMENTS = 48  # along the wire


def arc_points(kappa_per_mm: float, length_mm: float, n: int = SEGMENTS) -> NDArray[np.float64]:
    """Points along a wire clamped at the origin, leaving along +x, bending
    toward +y with curvature kappa (the circle of Eq. 2, centre (0, 1/kappa))."""
    s = np.linspace(0.0, length_mm, n)
    if abs(kappa_per_mm) < 1e-9:
        return np.column_stack([s, np.zeros(n), np.zeros(n)])
    k = kappa_per_mm
    return np.column_stack([np.sin(k * s) / k, (1.0 - np.cos(k * s)) / k, np.zeros(n)])


def tube_mesh(
    kappa_per_mm: float, length_mm: float, radius_mm: float, z_mm: float
) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """A tube around the planar arc: vertices (SEGMENTS*RING, 3) and faces."""
    s = np.linspace(0.0, length_mm, SEGMENTS)
    centre = arc_points(kappa_per_mm, length_mm)
    centre[:, 2] = z_mm
    normal = np.column_stack([-np.sin(kappa_per_mm * s), np.cos(kappa_per_mm * s), np.zeros(SEGMENTS)])
    phi = np.linspace(0.0, 2 * math.pi, RING, endpoint=False)
    ring_n = np.cos(phi)[None, :, None] * normal[:, None, :]
    ring_b = np.sin(phi)[None, :, None] * np.array([0.0, 0.0, 1.0])[None, None, :]
    verts = centre[:, None, :] + radius_mm * (ring_n + ring_b)
    faces = []
    for i in range(SEGMENTS - 1):
        for j in range(RING):
            a, b = i * RING + j, i * RING + (j + 1) % RING
            c, d = a + RING, b + RING
            faces += [(a, c, b), (b, c, d)]
    return verts.reshape(-1, 3).astype(np.float32), np.array(faces, dtype=np.uint32)


HOT_C = 75.0  # red from here up (the panel's legend reads the scale from GET /api/view)


def temperature_colour(T_C: float, cold_C: float = 22.0, hot_C: float = HOT_C) -> tuple[int, int, int]:
    """Blue at ambient through white (half way) to red at hot."""
    if not math.isfinite(T_C):
        return (128, 128, 128)
    u = min(max((T_C - cold_C) / (hot_C - cold_C), 0.0), 1.0)
    if u < 0.5:
        v = u / 0.5
        return (int(40 + 215 * v), int(90 + 165 * v), 255)
    v = (u - 0.5) / 0.5
    return (255, int(255 - 205 * v), int(255 - 215 * v))
