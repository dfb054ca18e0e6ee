"""The cannula in the 3D view (issue 11 §5): its viser nodes, the frame each redraw draws, and
what was drawn, read back from the nodes for `GET /api/view`.

On a rig with `[[joint]]` sections the view draws the cannula to scale (`view3d_cannula.py`):
the base clamp, the tube bent at each joint by its measured angle (the joint's encoder counts /
counts_per_deg, as the telemetry's `joint_angle_deg`), each joint's two wires beside its bend
coloured by their measured temperature (the view's colour scale), the reference pose (the
joint run's plan at the trajectory's clock) as a translucent ghost, and the tip's path. Live,
the frame comes from the newest telemetry row; in a replay, from the stored run's table at the
replay's time (`angle_deg`, `angle_ref_deg`: backend/instrument/joint_tables.py).

The tip's path: live, the last `TRAIL_POINTS` tips drawn; in a replay, the tip once a
`TRAIL_STEP_S` of run time over the `TRAIL_POINTS` steps up to the time shown (so a seek
draws the path that led there).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend import view3d_cannula as geo
from smalab.backend.rigfile_joints import CannulaRig
from smalab.backend.runtable import RunTable
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]
Colour = Callable[[float, float], tuple[int, int, int]]  # (T °C, ambient °C) -> RGB
JointRunOf = Callable[[int], dict[str, Any] | None]

TRAIL_POINTS = 300
TRAIL_STEP_S = 0.2  # s of run time between a replay's path points (one 200 ms PWM period)
BODY_COLOUR = (95, 95, 105)  # darker than the colour scale's white (a wire half way to hot)
GHOST_COLOUR = (60, 200, 90)
TRAIL_COLOUR = (250, 200, 40)


@dataclass(frozen=True)
class CannulaFrame:
    """What one redraw draws: per joint the measured angle and the reference (deg, NaN where
    none), per rig wire its temperature (°C), the row's run and trajectory clock, and in a
    replay the tip's path up to it (mm; None live: the drawn tip is appended) and the row's
    run time."""

    angles_deg: Array
    ref_deg: Array
    T_C: Array
    run_id: int | None = None
    t_traj_s: float | None = None
    trail_mm: Array | None = None
    t_s: float | None = None  # a replay: the run time of the row, s


def plan_reference_deg(joint_run: dict[str, Any] | None, t_traj_s: float, n_joints: int) -> Array:
    """Each joint's reference angle (deg) at the trajectory's clock: the plan's value of the
    period in force (zero-order hold, as the run file's `angle_ref_deg`), NaN outside the plan
    or for a joint it does not move."""
    out = np.full(n_joints, np.nan)
    if joint_run is None or not math.isfinite(t_traj_s):
        return out
    for p in joint_run["plan"]["joints"]:
        ts = p["t_s"]
        if not ts:
            continue
        step = ts[1] - ts[0] if len(ts) > 1 else 0.2
        if not 0.0 <= t_traj_s < ts[-1] + step - 1e-9:
            continue
        i = max(int(np.searchsorted(np.asarray(ts), t_traj_s + 1e-9, side="right")) - 1, 0)
        v = p["angle_ref_deg"][i]
        out[int(p["joint"])] = math.nan if v is None else float(v)
    return out


def live_frame(
    counts: NDArray[np.int64], counts_per_deg: Array, T_C: Array, run_id: int, t_traj_s: float,
    joint_run: dict[str, Any] | None,
) -> CannulaFrame:  # fmt: skip
    """A telemetry row's frame: the angle is the joint's counts over its counts per degree."""
    angles = np.asarray(counts, dtype=np.float64) / counts_per_deg
    ref = plan_reference_deg(joint_run, t_traj_s, len(angles))
    return CannulaFrame(angles, ref, np.asarray(T_C, dtype=np.float64), run_id or None,
                        t_traj_s if math.isfinite(t_traj_s) else None)  # fmt: skip


class ReplayTrail:
    """A stored run's tip path, computed once per replayed table."""

    def __init__(self, rig: CannulaRig, table: RunTable) -> None:
        self.table = table
        angles = table.joints.get("angle_deg")
        stride = max(1, round(TRAIL_STEP_S / table.tick_s))
        self.rows = np.arange(0, len(table.t_s), stride)
        if angles is None:
            self.tips = np.full((len(self.rows), 2), np.nan)
        else:
            self.tips = geo.tips_mm(rig.cannula, np.nan_to_num(angles[self.rows]))
            self.tips[~np.isfinite(angles[self.rows]).all(axis=1)] = np.nan

    def up_to(self, k: int) -> Array:
        n = int(np.searchsorted(self.rows, k, side="right"))
        tips: Array = self.tips[max(n - TRAIL_POINTS, 0) : n]
        return tips[np.isfinite(tips).all(axis=1)]


def replay_frame(table: RunTable, k: int, trail: ReplayTrail, n_joints: int) -> CannulaFrame:
    """Row k of a stored run's table: NaN angles where the run recorded none (a run not planned
    for the joints has no `angle_deg` in its table)."""
    nan = np.full(n_joints, np.nan)
    angles = table.joints.get("angle_deg")
    ref = table.joints.get("angle_ref_deg")
    t = float(table.t_traj_s[k])
    return CannulaFrame(
        np.asarray(angles[k], dtype=np.float64) if angles is not None else nan,
        np.asarray(ref[k], dtype=np.float64) if ref is not None else nan,
        np.asarray(table.T_meas_C[k], dtype=np.float64),
        None,
        t if math.isfinite(t) else None,
        trail.up_to(k),
        float(table.t_s[k]),
    )


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


class CannulaView:
    """The cannula's nodes in a viser scene, drawn from frames, read back for the API."""

    def __init__(self, rig: CannulaRig, counts_per_deg: Array, wire_d_mm: float, colour: Colour,
                 ambient_C: float, joint_run: JointRunOf | None = None) -> None:  # fmt: skip
        self.rig = rig
        self.cpd = np.asarray(counts_per_deg, dtype=np.float64)
        self.wire_r = wire_d_mm / 2.0
        self.side = geo.wire_offset_mm(wire_d_mm)
        self.colour = colour
        self.ambient_C = ambient_C
        self._joint_run = joint_run
        self._plans: tuple[int, dict[str, Any] | None] = (0, None)
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._replay_trail: ReplayTrail | None = None
        self.frame: CannulaFrame | None = None
        self._drawing = threading.Lock()  # a read-back sees one whole frame: its nodes and its row
        self.trail: Array = np.zeros((0, 2))
        self.line = geo.centreline(rig.cannula, [0.0] * rig.cannula.n_joints)

    @classmethod
    def of(cls, rig: CannulaRig | None, params: RigParams, wire: WireParams, colour: Colour,
           joint_run: JointRunOf | None) -> CannulaView | None:  # fmt: skip
        """The view's cannula on a rig with joints (None without): the angles from each joint's
        counts per degree as the rig file gives them to the driver (`RigParams.joints`)."""
        if rig is None:
            return None
        cpd = np.array([j.counts_per_deg for j in params.joints], dtype=np.float64)
        return cls(rig, cpd, wire.d_cm * 10.0, colour, params.ambient_C, joint_run)

    # -- the scene ---------------------------------------------------------------
    def build(self, server: Any, hide: list[Any]) -> None:
        """Add the cannula's nodes (straight until the first frame) and hide `hide` (the
        single-wire shapes: on a cannula rig the wires are drawn on the cannula)."""
        for h in hide:
            h.visible = False
        sc = server.scene
        c = self.rig.cannula
        reach = c.base_mm + sum(c.bend_mm) + sum(c.segments_mm)
        server.initial_camera.position = (reach * 0.5, -reach * 0.3, reach * 0.75)  # above, a little in front
        server.initial_camera.look_at = (reach * 0.5, reach * 0.05, 0.0)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        r = geo.BODY_RADIUS_MM
        sc.add_box(
            "/cannula/base", color=(90, 90, 100), dimensions=(4.0, 4 * r, 4 * r), position=(-2.0, 0.0, 0.0)
        )
        v, f = geo.tube(self.line.xy, self.line.heading, r)
        self.body = sc.add_mesh_simple("/cannula/body", v, f, color=BODY_COLOUR, side="double")
        self.ghost = sc.add_mesh_simple("/cannula/reference", v, f, color=GHOST_COLOUR, opacity=0.35,
                                        side="double", visible=False)  # fmt: skip
        self.wires: list[Any] = []
        for j, pair in enumerate(self.rig.pairs):
            for side, w in zip((1.0, -1.0), pair, strict=True):
                xy, th = geo.offset(self.line, j, side * self.side)
                v, f = geo.tube(xy, th, self.wire_r)
                self.wires.append(sc.add_mesh_simple(f"/cannula/joint{j}/wire{w}", v, f, color=(40, 90, 255)))
        x, y = self.line.tip_mm
        self.tip = sc.add_icosphere("/cannula/tip", radius=1.4 * r, color=TRAIL_COLOUR, position=(x, y, 0.0))
        self.path = sc.add_line_segments("/cannula/tip_path", np.zeros((1, 2, 3), np.float32), TRAIL_COLOUR,
                                         thickness=0.4, visible=False)  # fmt: skip
        self.label = sc.add_label("/cannula/label", "waiting for telemetry", position=(0.0, -8.0, 0.0))

    # -- feeding -----------------------------------------------------------------
    def row_fields(self, row: Any) -> dict[str, Any]:
        """What the view keeps of a telemetry row for the cannula (from the pump thread)."""
        return {"joint_counts": row["joint_counts"].astype(np.int64), "run_id": int(row["run_id"]),
                "t_traj_s": float(row["t_traj_s"])}  # fmt: skip

    def live(self, latest: dict[str, Any]) -> CannulaFrame:
        """The newest row's frame (the run's plan looked up once per run, on the redraw thread)."""
        rid = int(latest["run_id"])
        if self._plans[0] != rid:
            self._plans = (rid, self._joint_run(rid) if rid and self._joint_run is not None else None)
        return live_frame(
            latest["joint_counts"], self.cpd, latest["T"], rid, latest["t_traj_s"], self._plans[1]
        )

    def replayed(self, table: RunTable, k: int) -> CannulaFrame:
        if self._replay_trail is None or self._replay_trail.table is not table:
            self._replay_trail = ReplayTrail(self.rig, table)
        return replay_frame(table, k, self._replay_trail, self.rig.cannula.n_joints)

    # -- drawing (inside the view's atomic block) --------------------------------
    def draw(self, frame: CannulaFrame) -> None:
        with self._drawing:
            self._draw(frame)

    def _draw(self, frame: CannulaFrame) -> None:
        c = self.rig.cannula
        known = np.isfinite(frame.angles_deg)
        line = geo.centreline(c, np.where(known, frame.angles_deg, 0.0))
        self.body.vertices = geo.tube(line.xy, line.heading, geo.BODY_RADIUS_MM)[0]
        for j, pair in enumerate(self.rig.pairs):
            for i, (side, w) in enumerate(zip((1.0, -1.0), pair, strict=True)):
                xy, th = geo.offset(line, j, side * self.side)
                node = self.wires[2 * j + i]
                node.vertices = geo.tube(xy, th, self.wire_r)[0]
                node.color = self.colour(float(frame.T_C[w]), self.ambient_C)
        has_ref = np.isfinite(frame.ref_deg)
        if has_ref.any():  # a joint the plan does not move is drawn in the ghost where it is
            ref_line = geo.centreline(
                c, np.where(has_ref, frame.ref_deg, np.where(known, frame.angles_deg, 0.0))
            )
            self.ghost.vertices = geo.tube(ref_line.xy, ref_line.heading, 1.6 * geo.BODY_RADIUS_MM)[0]
        self.ghost.visible = bool(has_ref.any())
        tip = line.tip_mm
        self.tip.position = (tip[0], tip[1], 0.0)
        if frame.trail_mm is None:  # live
            if self.frame is not None and self.frame.trail_mm is not None:
                self._trail.clear()  # back from a replay
            if known.all() and (not self._trail or self._trail[-1] != tip):
                self._trail.append(tip)
            trail = np.array(self._trail, dtype=np.float64).reshape(-1, 2)
        else:
            trail = np.vstack([frame.trail_mm, [tip]]) if known.all() else frame.trail_mm
        if len(trail) >= 2:
            pts = np.column_stack([trail, np.zeros(len(trail))]).astype(np.float32)
            self.path.points = np.stack([pts[:-1], pts[1:]], axis=1)
        self.path.visible = len(trail) >= 2
        self.label.text = "; ".join(
            f"{name} {a:.1f}°" + (f" (ref {r:.1f}°)" if math.isfinite(r) else "") if math.isfinite(a)
            else f"{name}: no angle recorded"
            for name, a, r in zip(self.rig.names, frame.angles_deg, frame.ref_deg, strict=True)
        )  # fmt: skip
        self.line, self.frame, self.trail = line, frame, trail

    # -- read back -----------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """What is drawn, read from the nodes: each joint's angle as drawn (its tube's rings),
        the reference drawn (the ghost's), the tip (the tube's last ring), the tip's path."""
        with self._drawing:
            return self._snapshot()

    def _snapshot(self) -> dict[str, Any]:
        f = self.frame
        body = np.asarray(self.body.vertices)
        drawn = geo.angles_drawn_deg(body, self.line)
        ghost = np.asarray(self.ghost.vertices)
        ref = geo.angles_drawn_deg(ghost, self.line) if self.ghost.visible else [math.nan] * len(drawn)
        last = len(self.line.xy) - 1
        tip = geo.ring_centre(body, last)[:2]
        known = f.angles_deg if f is not None else np.full(len(drawn), np.nan)
        has_ref = f.ref_deg if f is not None else np.full(len(drawn), np.nan)
        return {
            "joints": [
                {
                    "joint": j,
                    "name": self.rig.names[j],
                    "wires": list(self.rig.pairs[j]),
                    "angle_deg": drawn[j] if math.isfinite(known[j]) else None,
                    "angle_ref_deg": _finite(ref[j]) if math.isfinite(has_ref[j]) else None,
                    "wire_T_C": [
                        _finite(float(f.T_C[w])) if f is not None else None for w in self.rig.pairs[j]
                    ],
                    "wire_colours": [list(self.wires[2 * j + i].color) for i in range(2)],
                }
                for j in range(len(drawn))
            ],
            "tip_mm": [float(v) for v in tip],
            "tip_ref_mm": [float(v) for v in geo.ring_centre(ghost, last)[:2]]
            if self.ghost.visible
            else None,
            "tip_path_mm": [[float(x), float(y)] for x, y in self.trail],
            "run_id": f.run_id if f is not None else None,
            "t_traj_s": f.t_traj_s if f is not None else None,
            "t_s": f.t_s if f is not None else None,
        }
