"""A headless check that ties the parts: a joint driven by the planner's programs.

Each PWM period: the planner's program says which wire is heated and to what
temperature; the switch rule (backend/control/joint.py) decides from the RTD
readings whether it may be (it never heats a wire while the other reads at or
above its hand-over threshold); that wire's temperature controller (today's
`model` or `paper`, backend/control/controllers.py, one per heating segment)
gives the width; the windows are laid in the period (backend/control/schedule.py)
and the joint plant (sim/joint_plant.py) advances. The moment is estimated
from the readings and the encoder (sim/joint_sensing.py). Pure: no clock, the
noise from a seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control.controllers import (
    Controller,
    ControllerName,
    ModelController,
    PaperController,
    PlantKnowledge,
)
from smalab.backend.control.joint import JointState as RuleState
from smalab.backend.control.joint import Side, SwitchRule, heated_side, joint_step
from smalab.backend.control.model import ModelGains
from smalab.backend.control.schedule import lay_windows, period_ticks
from smalab.backend.planning.joint_plan import JointPlan
from smalab.backend.trajectories import Sampled
from smalab.sim import joint_model, joint_sensing
from smalab.sim.joint_plant import JointRig, JointSim

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointRunOptions:
    controller: ControllerName = "model"
    # The model controller's integral off by default: on a ramp the lagging reading winds it up
    # to its +2 °C clamp, and outside its 1 °C band it freezes there, so the wire settles that
    # much too hot; a one-way wire cannot undo that bend by cooling (docs/joints.md, measured).
    model_gains: ModelGains = field(default_factory=lambda: ModelGains(ki_per_s=0.0))
    period_ms: float = 200.0
    max_width_ms: float = 178.0  # the instrument's cap under the 0.9 duty limit (docs/physics.md)
    rule: SwitchRule = field(default_factory=SwitchRule)
    seed: int = 0
    moment_Nmm: float = 0.0  # a constant external moment on the joint, N mm
    limit_C: float = 90.0  # the rig's trip: every output off above it


@dataclass(frozen=True)
class JointRunResult:
    t_s: Array
    clock_s: Array
    angle_ref_deg: Array
    angle_plan_deg: Array
    angle_meas_deg: Array
    T_true_C: Array  # (n, 2) at the end of each period
    T_meas_C: Array
    width_ms: Array  # (n, 2)
    moment_Nmm: Array  # the estimate, each period
    moment_u_Nmm: Array
    switches_used: int
    min_switches: int
    energy_J: tuple[float, float]
    peak_C: tuple[float, float]
    tripped: bool

    def rms_deg(self, mask: NDArray[np.bool_] | None = None) -> float:
        """RMS of measured - reference angle once the start-up preheat is over (clock > 0)."""
        m = self.clock_s > 0.0 if mask is None else mask
        e = self.angle_meas_deg[m] - self.angle_ref_deg[m]
        return float(math.sqrt(np.mean(e * e))) if e.size else math.nan

    @property
    def execution_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0


def _segments(T: Array, t: Array) -> list[tuple[int, int]]:
    """[start, end) index runs where the program is finite (one heating segment each)."""
    on = np.isfinite(T)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _controller(
    name: ControllerName, t: Array, T: Array, plant: PlantKnowledge, gains: ModelGains
) -> Controller:
    ref = Sampled(kind="table", name=None, duration_s=float(t[-1] - t[0]) + 0.2, t_s=t.copy(), T_C=T.copy())
    return ModelController(ref, plant, gains) if name == "model" else PaperController(ref, plant)


def run_joint(
    plan: JointPlan, jr: JointRig, plant: PlantKnowledge, o: JointRunOptions | None = None
) -> JointRunResult:
    o = o or JointRunOptions()
    sim = JointSim(jr, o.seed)
    tick_s = jr.thermal_rig.tick_s
    n_ticks = period_ticks(o.period_ms, tick_s)
    p = jr.joint
    thresholds = o.rule.thresholds_C((p.wire_a.M_f_C, p.wire_b.M_f_C))
    seg_of: list[dict[int, Controller]] = [{}, {}]
    for w in (0, 1):
        for a, b in _segments(plan.T_ref_C[:, w], plan.t_s):
            seg_of[w][a] = _controller(
                o.controller, plan.t_s[a:b], plan.T_ref_C[a:b, w], plant, o.model_gains
            )
    current: list[Controller | None] = [None, None]
    rule = RuleState()
    est = joint_model.assembled(p)
    n = len(plan.t_s)
    T_true = np.zeros((n, 2))
    T_meas = np.zeros((n, 2))
    widths = np.zeros((n, 2))
    angle = np.zeros(n)
    M = np.zeros(n)
    Mu = np.zeros(n)
    energy = np.zeros(2)
    peak = np.full(2, -math.inf)
    switches, last_heated = 0, None
    tripped = False
    for k in range(n):
        t = float(plan.t_s[k])
        reading = sim.state.thermal.reading_C
        for w in (0, 1):
            if k in seg_of[w]:
                current[w] = seg_of[w][k]
            if not math.isfinite(plan.T_ref_C[k, w]):
                current[w] = None
        asked = [w for w in (0, 1) if current[w] is not None]
        width = [0.0, 0.0]
        if asked and not tripped:
            side: Side = 0 if asked[0] == 0 else 1
            rule = joint_step(rule, side, (float(reading[0]), float(reading[1])), thresholds)
            heated = heated_side(rule)
            ctrl = current[heated] if heated is not None else None
            if heated is not None and ctrl is not None:
                width[heated] = min(max(ctrl.decide(t, float(reading[heated])), 0.0), o.max_width_ms)
                if last_heated is not None and heated != last_heated:
                    switches += 1
                last_heated = heated
        block = sim.step(lay_windows(width, n_ticks, tick_s * 1000.0), o.moment_Nmm)
        if float(block.T_true_C.max()) > o.limit_C:
            tripped = True  # outputs off from the next period on, latched
        energy += block.energy_J
        peak = np.maximum(peak, block.T_true_C.max(axis=0))
        T_true[k], T_meas[k] = block.T_true_C[-1], block.T_meas_C[-1]
        widths[k] = width
        angle[k] = math.degrees(block.angle_meas_rad)
        e = joint_sensing.estimate_moment(
            est,
            float(T_meas[k, 0]),
            float(T_meas[k, 1]),
            block.angle_meas_rad,
            p,
            noise_C=jr.thermal_rig.rtd.noise_C,
            angle_quantum_rad=jr.angle_quantum_rad,
        )
        est, M[k], Mu[k] = e.state, e.moment_Nmm, e.uncertainty_Nmm
    return JointRunResult(
        t_s=plan.t_s,
        clock_s=plan.clock_s,
        angle_ref_deg=plan.angle_ref_deg,
        angle_plan_deg=plan.angle_plan_deg,
        angle_meas_deg=angle,
        T_true_C=T_true,
        T_meas_C=T_meas,
        width_ms=widths,
        moment_Nmm=M,
        moment_u_Nmm=Mu,
        switches_used=switches,
        min_switches=plan.min_switches,
        energy_J=(float(energy[0]), float(energy[1])),
        peak_C=(float(peak[0]), float(peak[1])),
        tripped=tripped,
    )
