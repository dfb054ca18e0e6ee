"""The controllers a run can use, behind one small stateful adapter each.

The decisions themselves are the pure functions `paper_step` and `model_step`;
these classes only hold their state and the reference, and are what the
headless runner (and the loop) call once per PWM period per wire.
"""

from __future__ import annotations

import bisect
from dataclasses import asdict, dataclass, field
from typing import Literal, Protocol

from smalab.backend.control.feedforward import Eq13
from smalab.backend.control.heating_plan import HeatingPlan, plan_heating
from smalab.backend.control.model import ModelGains, ModelState, ModelTerms, model_step
from smalab.backend.control.paper import PaperGains, PaperState, PaperTerms, paper_step
from smalab.backend.control.planned import PlannedGains, PlannedState, PlannedTerms, planned_step
from smalab.backend.trajectories import Sampled
from smalab.sim.params import RigParams, ThermalParams

ControllerName = Literal["paper", "model", "planned"]
# A period's start time is a float sum that can land a hair before a sample's
# start (250 s as 249.99999999999997); it belongs to that sample.
SAMPLE_TOLERANCE_S = 1e-9
CONTROLLERS: tuple[ControllerName, ...] = ("paper", "model", "planned")


@dataclass(frozen=True)
class PlantKnowledge:
    """What a controller knows of the rig (its model, not the rig's truth)."""

    ambient_C: float = 22.0
    current_A: float = 2.0
    period_ms: float = 200.0
    sensor_lag_s: float = 0.3
    thermal: ThermalParams = field(default_factory=ThermalParams)
    eq13: Eq13 = field(default_factory=Eq13)

    @classmethod
    def for_rig(cls, rig: RigParams, period_ms: float) -> PlantKnowledge:
        """What the controllers know of this rig: its room, supply, sensor lag and Eqs. 11/12."""
        return cls(
            ambient_C=rig.ambient_C,
            current_A=rig.current_A,
            period_ms=period_ms,
            sensor_lag_s=rig.rtd.lag_s,
            thermal=rig.thermal,
        )


class Controller(Protocol):
    name: str

    def decide(self, t_s: float, T_meas_C: float) -> float:
        """The pulse width (ms) for the period starting at t_s."""
        ...

    def terms(self) -> dict[str, float | str]:
        """The last decision's parts, for telemetry."""
        ...


class PaperController:
    name = "paper"

    def __init__(self, ref: Sampled, plant: PlantKnowledge, gains: PaperGains | None = None) -> None:
        self.ref = ref
        self.plant = plant
        self.gains = gains or PaperGains()
        self.state = PaperState()
        self._terms: PaperTerms | None = None

    def decide(self, t_s: float, T_meas_C: float) -> float:
        T_d = self.ref.reference_scalar(t_s + SAMPLE_TOLERANCE_S)
        self.state, terms = paper_step(
            self.state,
            self.gains,
            T_d_C=T_d,
            T_meas_C=T_meas_C,
            T_first_C=float(self.ref.T_C[0]),
            ambient_C=self.plant.ambient_C,
            current_A=self.plant.current_A,
            period_ms=self.plant.period_ms,
            line=self.plant.eq13,
        )
        self._terms = terms
        return terms.width_ms

    def terms(self) -> dict[str, float | str]:
        return asdict(self._terms) if self._terms is not None else {}


class ModelController:
    name = "model"

    def __init__(self, ref: Sampled, plant: PlantKnowledge, gains: ModelGains | None = None) -> None:
        self.ref = ref
        self.plant = plant
        self.gains = gains or ModelGains()
        self.state = ModelState()
        self._terms: ModelTerms | None = None

    def decide(self, t_s: float, T_meas_C: float) -> float:
        P_s = self.plant.period_ms / 1000.0
        t_ahead = t_s + P_s + self.gains.lead_s
        self.state, terms = model_step(
            self.state,
            self.gains,
            T_meas_C=T_meas_C,
            T_d_now_C=self.ref.reference_scalar(t_s + SAMPLE_TOLERANCE_S),
            T_d_ahead_C=self.ref.reference_scalar(t_ahead + SAMPLE_TOLERANCE_S),
            T_d_before_C=self.ref.reference_scalar(t_ahead - self.gains.kick_window_s + SAMPLE_TOLERANCE_S),
            ambient_C=self.plant.ambient_C,
            current_A=self.plant.current_A,
            period_ms=self.plant.period_ms,
            sensor_lag_s=self.plant.sensor_lag_s,
            th=self.plant.thermal,
        )
        self._terms = terms
        return terms.width_ms

    def terms(self) -> dict[str, float | str]:
        return asdict(self._terms) if self._terms is not None else {}


class PlannedController:
    """Follows a heating plan optimised for the whole trajectory at construction
    (control.heating_plan; its CPU time is the constructor's), with the `model`
    controller's decision off the plan (control.planned). A step sequence is left to
    the `model` controller: the plan's least squares counts the rise to each set-point,
    which the steps' figure does not, and trades overshoot after it, which it does."""

    name = "planned"

    def __init__(
        self,
        ref: Sampled,
        plant: PlantKnowledge,
        *,
        preheat: bool,
        gains: PlannedGains | None = None,
        plan: HeatingPlan | None = None,
        max_width_ms: float | None = None,
    ) -> None:
        self.ref = ref
        self.plant = plant
        self.gains = gains or PlannedGains()
        self.inner = ModelController(ref, plant)
        self.plan = plan
        if plan is None and ref.kind != "steps":
            self.plan = plan_heating(
                ref,
                ambient_C=plant.ambient_C,
                current_A=plant.current_A,
                period_ms=plant.period_ms,
                sensor_lag_s=plant.sensor_lag_s,
                th=plant.thermal,
                start_C=float(ref.T_C[0]) if preheat else None,
                lag_weight=self.gains.plan_lag_weight,
                max_width_ms=max_width_ms,  # planned within the run's clamp, not cut by it
                strain_weight=self.gains.plan_strain_weight,
            )
        self.state: PlannedState | None = None
        self._terms: PlannedTerms | None = None

    def decide(self, t_s: float, T_meas_C: float) -> float:
        model_width = self.inner.decide(t_s, T_meas_C)
        if self.plan is None:
            return model_width
        self.state, terms = planned_step(
            self.state,
            self.gains,
            self.plan,
            t_s=t_s,
            T_meas_C=T_meas_C,
            model_width_ms=model_width,
            ambient_C=self.plant.ambient_C,
            current_A=self.plant.current_A,
            sensor_lag_s=self.plant.sensor_lag_s,
            th=self.plant.thermal,
        )
        self._terms = terms
        return terms.width_ms

    def terms(self) -> dict[str, float | str]:
        if self.plan is None:
            return self.inner.terms()
        return asdict(self._terms) if self._terms is not None else {}


class OpenLoop:
    """Fixed pulse widths, segment after segment (the paper's Fig. 11 experiments)."""

    name = "open_loop"

    def __init__(self, width_ms: float, schedule: tuple[tuple[float, float], ...] = ()) -> None:
        self.width_ms = width_ms
        self._starts = [s for s, _ in schedule]
        self._widths = [w for _, w in schedule]

    def decide(self, t_s: float, T_meas_C: float) -> float:
        if self._starts:
            i = bisect.bisect_right(self._starts, t_s + 1e-9) - 1
            self.width_ms = self._widths[max(i, 0)]
        return self.width_ms

    def terms(self) -> dict[str, float | str]:
        return {"width_ms": self.width_ms, "rule": "open_loop"}


class HeldOff:
    """A wire held off for the whole run: width 0, no reference."""

    name = "off"

    def decide(self, t_s: float, T_meas_C: float) -> float:
        return 0.0

    def terms(self) -> dict[str, float | str]:
        return {"width_ms": 0.0, "rule": "held_off"}


def needs_plan(name: str, ref: Sampled) -> bool:
    """This controller on this reference makes a heating plan (a step sequence is left to
    `model`, an open-loop trajectory or a joint planner's program has no controller's plan)."""
    return name == "planned" and ref.open_loop_width_ms is None and ref.kind != "steps"


def make_controller(
    name: ControllerName,
    ref: Sampled,
    plant: PlantKnowledge,
    *,
    preheat: bool = False,
    plan: HeatingPlan | None = None,
    max_width_ms: float | None = None,
) -> Controller:
    """The controller for a run; open-loop trajectories need none. preheat: the run
    holds the first value before its clock starts (the `planned` controller's plan
    starts there; without, from rest in the room). plan: the `planned` controller's
    plan made beforehand (None: made here, now, within max_width_ms: the run's clamp)."""
    if ref.open_loop_width_ms is not None:
        return OpenLoop(ref.open_loop_width_ms, ref.open_loop_schedule)
    if name == "paper":
        return PaperController(ref, plant)
    if name == "model":
        return ModelController(ref, plant)
    if name == "planned":
        return PlannedController(ref, plant, preheat=preheat, plan=plan, max_width_ms=max_width_ms)
    raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
