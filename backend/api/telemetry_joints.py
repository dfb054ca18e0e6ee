"""A joint rig's telemetry: each joint's measured angle, its reference and the moment estimate.

Additive WS fields (old clients ignore them): `joint_angle_deg`,
`joint_angle_ref_deg`, `moment_Nmm`, `moment_u_Nmm`, lists per joint, each
as long as `tick`. The angle is the sensor's counts over its counts per degree;
the reference is the running joint run's plan (backend/instrument/joint_runs.py)
at the trajectory's clock, null outside a joint run. The moment is estimated
at each PWM period's end (sim/joint_sensing.py) and held; the estimator
follows the wires' history from the first period the hub sees of the run, so
a client that joins mid-run may see it settle; the run file's `moment_Nmm`
(written at the run's end) follows the run from its start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.sim import joint_model, joint_sensing
from smalab.sim.joint_model import JointParams, JointState
from smalab.sim.params import RigParams, WireParams

JointRunOf = Callable[[int], dict[str, Any] | None]
JOINT_FIELDS = {"joint_angle_deg", "joint_angle_ref_deg", "moment_Nmm", "moment_u_Nmm"}


class JointTelemetry:
    def __init__(self, rig: RigParams, wire: WireParams, period_ticks: int, joint_run: JointRunOf) -> None:
        self.rig = rig
        self.wire = wire
        self.per = max(1, period_ticks)
        self.cpd = np.array([j.counts_per_deg for j in rig.joints], dtype=np.float64)
        self.params = [JointParams(wire, wire, j.mount) for j in rig.joints]
        self._joint_run = joint_run
        self._run: tuple[int, dict[str, Any] | None] = (0, None)
        self._est: list[JointState] = []
        self._M = np.full(len(rig.joints), np.nan)
        self._Mu = np.full(len(rig.joints), np.nan)

    def _start(self, run_id: int) -> dict[str, Any] | None:
        if self._run[0] != run_id:
            self._run = (run_id, self._joint_run(run_id) if run_id else None)
            self._est = [joint_model.assembled(p) for p in self.params]
            self._M[:] = np.nan
            self._Mu[:] = np.nan
        return self._run[1]

    def fields(self, rows: NDArray[np.void]) -> dict[str, list[list[float | None]]]:
        if not len(self.cpd) or "joint_counts" not in (rows.dtype.names or ()):
            return {}
        angle = rows["joint_counts"].astype(np.float64) / self.cpd
        n, J = angle.shape
        ref = np.full((n, J), np.nan)
        M = np.full((n, J), np.nan)
        Mu = np.full((n, J), np.nan)
        T = rows["T_meas_C"]
        for i in range(n):
            run_id = int(rows["run_id"][i])
            joint_run = self._start(run_id)
            if joint_run is not None:
                t = float(rows["t_traj_s"][i])
                for p in joint_run["plan"]["joints"]:
                    ref[i, p["joint"]] = _at(p, t)
                if int(rows["tick"][i] + 1) % self.per == 0:  # a period's end (estimates are held)
                    self._estimate(joint_run, T[i], angle[i])
            M[i], Mu[i] = self._M, self._Mu
        return {
            "joint_angle_deg": _per_joint(angle),
            "joint_angle_ref_deg": _per_joint(ref),
            "moment_Nmm": _per_joint(M),
            "moment_u_Nmm": _per_joint(Mu),
        }

    def _estimate(self, joint_run: dict[str, Any], T: NDArray[Any], angle: NDArray[Any]) -> None:
        for k, (a, b) in enumerate(joint_run["pairs"]):
            e = joint_sensing.estimate_moment(
                self._est[k], float(T[a]), float(T[b]), math.radians(float(angle[k])), self.params[k],
                noise_C=self.rig.rtd.noise_C, angle_quantum_rad=math.radians(1.0 / float(self.cpd[k])),
            )  # fmt: skip
            self._est[k], self._M[k], self._Mu[k] = e.state, e.moment_Nmm, e.uncertainty_Nmm


def _at(plan: dict[str, Any], t: float) -> float:
    ts = plan["t_s"]
    if not ts or not 0.0 <= t or t >= ts[-1] + (ts[1] - ts[0] if len(ts) > 1 else 0.2):
        return math.nan
    i = int(np.searchsorted(np.asarray(ts), t + 1e-9, side="right")) - 1
    v = plan["angle_ref_deg"][max(i, 0)]
    return math.nan if v is None else float(v)


def _per_joint(a: NDArray[np.float64]) -> list[list[float | None]]:
    return [[None if math.isnan(v) else v for v in a[:, k].tolist()] for k in range(a.shape[1])]
