"""The 3D view: viser, in the backend process, on its own port on loopback only.

Browsers reach it through the API's port (`api/viewproxy.py`: /view/), behind the same
Host/Origin guard and token as the rest of the API; its own port is never bound beyond
127.0.0.1, whatever address the API is served on, and answers only requests that carry the
proxy's secret header (`view3d_guard.proxy_only`); the wires' tubes are made in view3d_mesh.

Each wire is drawn as a tube of its real size (mm) bent to the curvature the
constitutive model predicts from the measured temperature (Eq. 1), coloured
by temperature; the encoder's measured shape (Eq. 2, then Eq. 1) is a ghost
beside it; the clamp, the encoder's axis and its pin (Fig. 4) are simple
shapes. The view follows the telemetry (the pump hands it every batch; only
the newest row is kept) and redraws from its own thread about 30 times a
second, never from the control loop. It can also replay a stored run.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend import derived
from smalab.backend.errors import Invalid
from smalab.backend.instrument.listeners import Notification, Telemetry
from smalab.backend.replayclock import ReplayClock
from smalab.backend.rigfile_joints import CannulaRig
from smalab.backend.runtable import RunTable
from smalab.backend.view3d_cannula_scene import CannulaFrame, CannulaView, JointRunOf
from smalab.backend.view3d_guard import LOOPBACK, PROXY_PATH, drop_share_url, guarded_viser_serve
from smalab.backend.view3d_mesh import HOT_C, RING, temperature_colour, tube_mesh
from smalab.backend.viewreplay import Replay
from smalab.sim import geometry
from smalab.sim.params import RigParams, WireParams

log = logging.getLogger("smalab.view3d")

REDRAW_HZ = 30.0
WIRE_GAP_MM = 4.0  # wires side by side, along z


@dataclass
class WireShape:
    kappa_model_per_mm: float
    kappa_measured_per_mm: float | None
    theta_rad: float | None
    T_C: float


class WireView:
    def __init__(self, rig: RigParams, wire: WireParams, port: int, cannula: CannulaRig | None = None,
                 joint_run: JointRunOf | None = None) -> None:  # fmt: skip
        self.rig = rig
        self.cannula = CannulaView.of(cannula, rig, wire, temperature_colour, joint_run)  # None: no joints
        self.wire = wire
        self.port_asked = port
        self.proxy_secret = secrets.token_urlsafe(32)  # sent by the API's proxy alone (PROXY_HEADER)
        self._latest: dict[str, Any] | None = None
        self._model = derived.ModelStrains(rig, wire)  # the live model wires' history (every row)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._play: Replay | None = None
        self._replay_lock = threading.Lock()  # one start, move or stop of a replay at a time
        self._drawing = threading.Lock()  # a live row kept before a replay began is not drawn over it
        self.replaying: int | None = None
        self.updates = 0
        self.shapes: list[WireShape] = []
        self.server: Any = None
        self.port: int | None = None

    # -- life ----------------------------------------------------------------
    def start(self) -> None:
        import viser

        with contextlib.redirect_stdout(io.StringIO()), guarded_viser_serve(self.proxy_secret) as guarded:
            self.server = viser.ViserServer(host=LOOPBACK, port=self.port_asked, verbose=False)  # banner
        if not guarded:
            log.error(
                "viser started without the proxy-only guard: its loopback port is open to local clients"
            )
        self.port = int(self.server.get_port())
        drop_share_url(self.server)
        self.server.gui.configure_theme(control_width="small", show_logo=False, show_share_button=False)
        panel = self.server.gui.main_panel  # viser's developer sidebar: docked, minimized (a click opens it)
        panel.dock_right()
        panel.minimize()
        self._build_scene()
        self._thread = threading.Thread(target=self._redraw_loop, name="smalab-view3d", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self.stop_replay()
        if self._thread is not None:
            self._thread.join(2.0)
        if self.server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                self.server.stop()

    @property
    def url(self) -> str | None:
        """Where browsers find the view: a path on the API's own port (None until started)."""
        return PROXY_PATH if self.port is not None else None

    # -- scene ---------------------------------------------------------------
    def _z(self, w: int) -> float:
        return (w - (self.rig.n_wires - 1) / 2) * WIRE_GAP_MM

    def _build_scene(self) -> None:
        sc = self.server.scene
        wire = self.wire
        length = wire.length_cm * 10
        radius = wire.d_cm * 10 / 2
        enc = self.rig.encoder
        # Framed on the wire: from the front and a little above, the arc's plane tilted toward us.
        self.server.initial_camera.position = (length * 0.45, -length * 0.6, length * 0.75)
        self.server.initial_camera.look_at = (length * 0.4, length * 0.3, 0.0)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        clamp = sc.add_box("/clamp", color=(90, 90, 100), position=(-1.0, 0.0, 0.0),
                           dimensions=(2.0, 2.0, self.rig.n_wires * WIRE_GAP_MM + 1.0))  # fmt: skip
        below = -(self.rig.n_wires * WIRE_GAP_MM) / 2 - 1.5  # the encoder sits under the wires' plane
        encoder = sc.add_cylinder(
            "/encoder", radius=1.2, height=2.0, color=(60, 60, 60),
            position=(enc.x_cm * 10, enc.y_cm * 10, below),
        )  # fmt: skip
        self.tubes = []
        self.ghosts = []
        self.pins = []
        straight = self._kappa(self.wire.eps_L)
        for w in range(self.rig.n_wires):
            v, f = tube_mesh(straight, length, radius, self._z(w))
            self.tubes.append(sc.add_mesh_simple(f"/wire{w}/model", v, f, color=(40, 90, 255), side="double"))
            self.ghosts.append(
                sc.add_mesh_simple(
                    f"/wire{w}/measured", v, f, color=(200, 200, 200), opacity=0.35, side="double"
                )
            )
            self.pins.append(
                sc.add_icosphere(
                    f"/wire{w}/pin",
                    radius=0.45,
                    color=(250, 200, 40),
                    position=((enc.L_cm + enc.x_cm) * 10, enc.y_cm * 10, self._z(w)),
                )  # fmt: skip
            )
        self.label = sc.add_label("/label", "waiting for telemetry", position=(0.0, -4.0, 0.0))
        if self.cannula:
            self.cannula.build(self.server, [clamp, encoder, *self.tubes, *self.ghosts, *self.pins])

    def _kappa(self, strain: float) -> float:
        """Eq. 1, in 1/mm."""
        return float(geometry.curvature_from_strain(strain, self.wire)) / 10.0

    # -- feeding -----------------------------------------------------------------
    def listener(self, note: Notification) -> None:
        """From the pump thread: keep only the newest row (events change nothing drawn)."""
        if not isinstance(note, Telemetry) or not len(note.rows):
            return
        eps = self._model(note.rows["T_meas_C"], note.rows["run_id"])  # every row: the history
        if self.replaying is not None:
            return
        row = note.rows[-1]
        with self._lock:
            self._latest = {
                "T": row["T_meas_C"].astype(np.float64),
                "eps": eps[-1],
                "counts": row["encoder_counts"].astype(np.int64),
                **(self.cannula.row_fields(row) if self.cannula else {}),
            }

    def shapes_for(
        self, T: NDArray[np.float64], counts: NDArray[np.int64] | None, eps: NDArray[np.float64] | None = None
    ) -> list[WireShape]:
        """The wires drawn: the model wire bent to `eps` (its strain with its history: the live
        rows', a replayed run's table's; None: the straightened wire brought to T)."""
        if eps is None:
            eps = derived.model_strain(T, self.rig, self.wire)[0]
        out = []
        for w in range(len(T)):
            k_meas = theta = None
            if counts is not None:
                theta = float(geometry.angle_from_counts(counts[w], self.rig.encoder))
                k_meas = float(geometry.curvature_from_angle(theta, self.rig.encoder)) / 10.0
            out.append(WireShape(self._kappa(float(eps[w])), k_meas, theta, float(T[w])))
        return out

    def _redraw_loop(self) -> None:
        period = 1.0 / REDRAW_HZ
        while not self._stop.wait(period):
            with self._lock:
                latest, self._latest = self._latest, None
            if latest is None:
                continue
            try:
                with self._drawing:
                    if self.replaying is None:
                        self.draw(self.shapes_for(latest["T"], latest["counts"], latest["eps"]),
                                  self.cannula.live(latest) if self.cannula else None)  # fmt: skip
            except Exception:  # a viewer problem must not end the view
                log.exception("3D view redraw failed")

    def draw(self, shapes: list[WireShape], cannula: CannulaFrame | None = None) -> None:
        length = self.wire.length_cm * 10
        radius = self.wire.d_cm * 10 / 2
        enc = self.rig.encoder
        with self.server.atomic():
            for w, sh in enumerate(shapes):
                v, _ = tube_mesh(sh.kappa_model_per_mm, length, radius, self._z(w))
                self.tubes[w].vertices = v
                self.tubes[w].color = temperature_colour(sh.T_C, self.rig.ambient_C)
                if sh.kappa_measured_per_mm is not None and sh.theta_rad is not None:
                    g, _ = tube_mesh(sh.kappa_measured_per_mm, length, radius * 1.6, self._z(w))
                    self.ghosts[w].vertices = g
                    self.pins[w].position = (
                        (enc.L_cm * math.cos(sh.theta_rad) + enc.x_cm) * 10,
                        (enc.L_cm * math.sin(sh.theta_rad) + enc.y_cm) * 10,
                        self._z(w),
                    )
            T_text = ", ".join(f"{sh.T_C:.1f}" for sh in shapes)
            play = self._play if self.replaying is not None else None
            mode = f"replaying run {play.run_id} at t = {play.shown_s:.1f} s" if play else "live"
            self.label.text = f"{mode}: T = {T_text} °C"
            if self.cannula and cannula is not None:
                self.cannula.draw(cannula)
        self.shapes = shapes
        self.updates += 1

    # -- replay -------------------------------------------------------------------
    def replay(
        self,
        run_id: int,
        load: Callable[[], RunTable],
        *,
        speed: float | None = None,
        t_s: float | None = None,
        paused: bool | None = None,
        hold: bool | None = None,
    ) -> None:
        """Play stored run `run_id` into the view at `speed` times real time from run time `t_s`
        (s), or move, pause or speed up the replay of it already going (what is None is kept;
        a new replay starts at 0 s, playing, at 1x). `load` reads the run's table (only for a
        new replay). Raises Invalid for a time outside the run (changing nothing)."""
        with self._replay_lock:
            play = self._play if self._play is not None and self._play.run_id == run_id else None
            play = play if play is not None and play.alive else None
            table = play.table if play is not None else load()
            if len(table.t_s) == 0:
                raise Invalid(f"run {run_id} has no data to replay")
            end_s = float(table.t_s[-1])
            if t_s is not None and not 0.0 <= t_s <= end_s:
                raise Invalid(f"t_s = {t_s:g} s is outside run {run_id}: 0 to {end_s:.3f} s")
            now = time.monotonic()
            if play is not None:
                play.move(now, t_s=t_s, speed=speed, paused=paused, hold=hold)
                return
            self._stop_replay_locked()
            clock = ReplayClock(end_s, t_s or 0.0, speed or 1.0, bool(paused), now)

            def draw(k: int) -> None:
                c = self.cannula.replayed(table, k) if self.cannula else None
                with self._drawing:
                    eps = table.strain_model[k]  # the run's whole history: the state at k
                    self.draw(self.shapes_for(table.T_meas_C[k], table.encoder_counts[k], eps), c)

            self._play = Replay(run_id, table, clock, bool(hold), draw, self._replay_ended)
            self.replaying = run_id
            self._play.start()

    def _replay_ended(self, play: Replay) -> None:
        self.replaying = None if self._play is play else self.replaying

    def stop_replay(self) -> None:
        """Back to live telemetry."""
        with self._replay_lock:
            self._stop_replay_locked()

    def _stop_replay_locked(self) -> None:
        play, self._play, self.replaying = self._play, None, None
        if play is not None:
            play.stop()

    def replay_state(self) -> dict[str, Any] | None:
        play = self._play
        return play.state() if play is not None and self.replaying == play.run_id else None

    def snapshot(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "updates": self.updates,
            "clients": len(self.server.get_clients()) if self.server is not None else 0,
            "replaying": self.replaying,
            "replay": self.replay_state(),
            "colour_scale": {"cold_C": self.rig.ambient_C, "hot_C": HOT_C},
            "cannula": self.cannula.snapshot() if self.cannula else None,
            "wires": [
                {
                    "curvature_model_per_mm": sh.kappa_model_per_mm,
                    "curvature_measured_per_mm": sh.kappa_measured_per_mm,
                    "T_C": sh.T_C,
                    "drawn_tip_mm": [float(x) for x in self.tubes[w].vertices[-RING:].mean(axis=0)],
                }
                for w, sh in enumerate(self.shapes)
            ],
        }
