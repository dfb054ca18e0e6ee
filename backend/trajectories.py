"""Trajectories: the JSON format (also the API's), CSV tables, sampling and validation.

A trajectory is sampled into a zero-order-hold reference: the controller gets
sample i's temperature from t_s[i] until t_s[i + 1] (the paper samples its
polynomials every 2 s). Strain trajectories are converted along the
wire's branch at the rig's load (backend/strain_reference.py: heating law
falling, detwinning band rising), or by the heating law (sim.constitutive)
for a wire in a joint.
"""

from __future__ import annotations

import bisect
import csv
import io
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from smalab.backend import strain_reference
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]

MAX_SAMPLES = 1_000_000
MAX_POLY_DEGREE = 12
QUASI_STATIC_STRAIN_RATE = strain_reference.QUASI_STATIC_STRAIN_RATE  # 1/s
QUASI_STATIC_HEATING_RATE = 1.6  # °C/s, the paper's equivalent (section 3.2)


class TrajectoryError(ValueError):
    """A trajectory that cannot run; the message names the time and the value."""


class StrictSpec(BaseModel):
    """A spec read from a user's file: no unknown keys, no inf/NaN, immutable once read, and
    strict: a number is a number (`true` or `"45"` for a time or a temperature is refused,
    not read as 1.0 or 45.0; an integer is still a number)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


class Step(StrictSpec):
    T_C: float = Field(description="Setpoint, °C")
    hold_s: float = Field(gt=0, description="How long the setpoint is held, s")


class StepsTrajectory(StrictSpec):
    kind: Literal["steps"]
    name: str | None = Field(default=None, max_length=200)
    steps: list[Step] = Field(min_length=1, max_length=10_000)
    allow_fast: bool = Field(default=False, strict=True)  # `"yes"` is not true


class PolynomialTrajectory(StrictSpec):
    kind: Literal["polynomial"]
    name: str | None = Field(default=None, max_length=200)
    variable: Literal["temperature", "strain"] = "temperature"
    coefficients: list[float] = Field(min_length=1, description="c0, c1, ... with t in s")
    duration_s: float = Field(gt=0)
    sample_s: float = Field(default=2.0, gt=0)
    allow_fast: bool = Field(default=False, strict=True)  # `"yes"` is not true


class TableTrajectory(StrictSpec):
    kind: Literal["table"]
    name: str | None = Field(default=None, max_length=200)
    variable: Literal["temperature", "strain"] = "temperature"
    t_s: list[float] = Field(min_length=1, max_length=MAX_SAMPLES)
    values: list[float] = Field(min_length=1, max_length=MAX_SAMPLES)
    sample_s: float = Field(default=2.0, gt=0)
    allow_fast: bool = Field(default=False, strict=True)  # `"yes"` is not true


class OpenLoopSegment(StrictSpec):
    width_ms: float = Field(ge=0, description="Pulse width, ms")
    duration_s: float = Field(gt=0, description="How long this width is held, s")


class OpenLoopTrajectory(StrictSpec):
    """A fixed pulse width for duration_s (the paper's Fig. 11 experiments), or a
    list of segments of fixed widths one after another (an identification plan)."""

    kind: Literal["open_loop"]
    name: str | None = Field(default=None, max_length=200)
    width_ms: float | None = Field(default=None, ge=0, description="Fixed pulse width, ms")
    duration_s: float | None = Field(default=None, gt=0)
    segments: list[OpenLoopSegment] | None = Field(default=None, min_length=1, max_length=500)

    @model_validator(mode="after")
    def _one_form(self) -> OpenLoopTrajectory:
        fixed = self.width_ms is not None and self.duration_s is not None
        if self.segments is not None and (self.width_ms is not None or self.duration_s is not None):
            raise ValueError("give either width_ms and duration_s, or segments, not both")
        if self.segments is None and not fixed:
            raise ValueError("give width_ms and duration_s (or a list of segments)")
        return self

    def schedule(self) -> list[OpenLoopSegment]:
        if self.segments is not None:
            return list(self.segments)
        assert self.width_ms is not None and self.duration_s is not None
        return [OpenLoopSegment(width_ms=self.width_ms, duration_s=self.duration_s)]


Trajectory = Annotated[
    StepsTrajectory | PolynomialTrajectory | TableTrajectory | OpenLoopTrajectory,
    Field(discriminator="kind"),
]
TRAJECTORY_ADAPTER: TypeAdapter[Trajectory] = TypeAdapter(Trajectory)


@dataclass(frozen=True)
class RigLimits:
    """What validation needs to know of the rig and the controller's wire model."""

    ambient_C: float = 22.0
    max_temperature_C: float = 90.0
    a2_per_s: float = 0.047  # passive cooling rate constant, 1/s
    period_ms: float = 200.0
    wire: WireParams = field(default_factory=WireParams)
    sigma_MPa: float = 0.0  # the load the strain conversion assumes
    stiffness_MPa: float = 0.0  # a spring load's stiffness, MPa per unit strain (0: a constant load)
    antagonist: bool = False  # every wire is in a joint: its antagonist straightens it (one_way.py)

    @classmethod
    def for_rig(
        cls,
        rig: RigParams,
        model_wire: WireParams,
        max_temperature_C: float,
        period_ms: float,
        antagonist: bool = False,
    ) -> RigLimits:
        return cls(
            ambient_C=rig.ambient_C,
            max_temperature_C=max_temperature_C,
            a2_per_s=rig.thermal.a2_per_s,
            period_ms=period_ms,
            wire=model_wire,
            sigma_MPa=rig.load.sigma_MPa,
            stiffness_MPa=rig.load.stiffness_MPa if rig.load.kind == "spring" else 0.0,
            antagonist=antagonist,
        )


@dataclass(frozen=True)
class Sampled:
    """A trajectory ready to run: a zero-order-hold reference, or an open-loop width."""

    kind: str
    name: str | None
    duration_s: float
    t_s: Array  # sample start times, s (t_s[0] == 0)
    T_C: Array  # reference temperature of each sample, °C (empty for open loop)
    strain: Array | None = None  # the strain asked for, when variable == "strain"
    open_loop_width_ms: float | None = None
    open_loop_schedule: tuple[tuple[float, float], ...] = ()  # (start s, width ms) of each segment
    warnings: tuple[str, ...] = ()

    def reference_scalar(self, t: float) -> float:
        """reference_at for one time, without numpy's per-call overhead."""
        i = bisect.bisect_right(self._t_list, t) - 1
        return self._T_list[min(max(i, 0), len(self._T_list) - 1)]

    @cached_property
    def _t_list(self) -> list[float]:
        return [float(v) for v in self.t_s]

    @cached_property
    def _T_list(self) -> list[float]:
        return [float(v) for v in self.T_C]

    def reference_at(self, t: Array | float) -> Array:
        """The zero-order-hold reference at time(s) t, °C."""
        idx = np.searchsorted(self.t_s, np.asarray(t, dtype=np.float64), side="right") - 1
        return np.asarray(self.T_C[np.clip(idx, 0, len(self.T_C) - 1)])


def parse_json(data: object) -> Trajectory:
    """Validate a decoded JSON object as a trajectory (raises TrajectoryError)."""
    try:
        return TRAJECTORY_ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise TrajectoryError(describe_validation_error(exc)) from None


def total_duration_s(traj: Trajectory) -> float:
    """How long `traj` runs, s, from its spec alone (no sampling); inf where the sum overflows."""
    if isinstance(traj, StepsTrajectory):
        return float(sum(step.hold_s for step in traj.steps))
    if isinstance(traj, OpenLoopTrajectory):
        return float(sum(seg.duration_s for seg in traj.schedule()))
    if isinstance(traj, TableTrajectory):
        return float(max(traj.t_s))
    return float(traj.duration_s)


def check_duration(traj: Trajectory, max_s: float) -> float:
    """Refuse a trajectory whose total duration is not finite or over `max_s` (TrajectoryError)."""
    total = total_duration_s(traj)
    if not math.isfinite(total):
        raise TrajectoryError("the trajectory's total duration is not a finite number of seconds")
    if total > max_s:
        raise TrajectoryError(f"the trajectory lasts {total:.6g} s; the limit is {max_s:g} s")
    return total


def describe_validation_error(exc: ValidationError) -> str:
    """pydantic's errors as one readable line."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "trajectory"
        parts.append(f"{loc}: {err['msg']}")
    return "; ".join(parts)


def parse_csv(text: str, sample_s: float = 2.0, name: str | None = None) -> TableTrajectory:
    """A CSV with the header `t_s,T_C` or `t_s,strain` as a table trajectory."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise TrajectoryError("CSV is empty; expected a header t_s,T_C or t_s,strain") from None
    if header not in (["t_s", "T_C"], ["t_s", "strain"]):
        raise TrajectoryError(f"CSV header must be t_s,T_C or t_s,strain, got {','.join(header)}")
    variable: Literal["temperature", "strain"] = "temperature" if header[1] == "T_C" else "strain"
    t: list[float] = []
    v: list[float] = []
    for lineno, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 2:
            raise TrajectoryError(f"CSV line {lineno}: expected 2 values, got {len(row)}")
        if len(t) >= MAX_SAMPLES:
            raise TrajectoryError(f"CSV has more than {MAX_SAMPLES} rows")
        try:
            t.append(float(row[0]))
            v.append(float(row[1]))
        except ValueError:
            raise TrajectoryError(f"CSV line {lineno}: not a number: {','.join(row)}") from None
    if not t:
        raise TrajectoryError("CSV has a header but no rows")
    try:
        return TableTrajectory(kind="table", name=name, variable=variable, t_s=t, values=v, sample_s=sample_s)
    except ValidationError as exc:
        raise TrajectoryError(describe_validation_error(exc)) from None


def _check_count(duration_s: float, sample_s: float) -> int:
    count = math.ceil(duration_s / sample_s - 1e-9)
    if count > MAX_SAMPLES:
        raise TrajectoryError(
            f"{duration_s} s sampled every {sample_s} s is {count} samples; the limit is {MAX_SAMPLES}"
        )
    return max(count, 1)


def _strain_to_temperature(t: Array, eps: Array, limits: RigLimits, allow_fast: bool) -> Array:
    """The strain trajectory's checks and its temperature reference (backend/strain_reference.py)."""
    try:
        return strain_reference.reference_for_trajectory(
            t,
            eps,
            limits.wire,
            sigma_MPa=limits.sigma_MPa,
            stiffness_MPa=limits.stiffness_MPa,
            antagonist=limits.antagonist,
            cold_C=limits.ambient_C,
            a2_per_s=limits.a2_per_s,
            allow_fast=allow_fast,
        )
    except strain_reference.StrainReferenceError as exc:
        raise TrajectoryError(str(exc)) from None


def _check_temperatures(t: Array, T: Array, limits: RigLimits, allow_fast: bool, continuous: bool) -> None:
    bad = ~np.isfinite(T)
    if bad.any():
        i = int(np.argmax(bad))
        raise TrajectoryError(
            f"temperature {T[i]} at t = {t[i]:g} s is not a finite number (strain too small?)"
        )
    low = T < limits.ambient_C
    if low.any():
        i = int(np.argmax(low))
        raise TrajectoryError(
            f"temperature {T[i]:.4g} °C at t = {t[i]:g} s is below ambient {limits.ambient_C:g} °C; "
            "cooling is passive and cannot go there"
        )
    high = T > limits.max_temperature_C
    if high.any():
        i = int(np.argmax(high))
        raise TrajectoryError(
            f"temperature {T[i]:.4g} °C at t = {t[i]:g} s is above the rig's limit "
            f"{limits.max_temperature_C:g} °C"
        )
    if not continuous or len(T) < 2:
        return
    dt = np.diff(t)
    rate = np.diff(T) / dt
    if not allow_fast:
        over = rate > QUASI_STATIC_HEATING_RATE * (1 + 1e-9)
        if over.any():
            i = int(np.argmax(over))
            raise TrajectoryError(
                f"heating rate {rate[i]:.3g} °C/s at t = {t[i]:g} s is above the quasi-static limit "
                f"{QUASI_STATIC_HEATING_RATE:g} °C/s; set allow_fast to run it anyway"
            )
    # Passive cooling: from T[i] with no heat, T_amb + (T[i] - T_amb) exp(-a2 dt).
    floor = limits.ambient_C + (T[:-1] - limits.ambient_C) * np.exp(-limits.a2_per_s * dt)
    too_fast = T[1:] < floor - 1e-6
    if too_fast.any():
        i = int(np.argmax(too_fast))
        raise TrajectoryError(
            f"cooling from {T[i]:.4g} °C to {T[i + 1]:.4g} °C at t = {t[i]:g} s in {dt[i]:g} s is faster "
            f"than passive cooling can follow (at best {floor[i]:.4g} °C)"
        )


def sample(traj: Trajectory, limits: RigLimits) -> Sampled:
    """Sample and validate a trajectory for this rig (raises TrajectoryError)."""
    warnings: list[str] = []
    if isinstance(traj, OpenLoopTrajectory):
        segments = traj.schedule()
        starts: list[float] = []
        t_end = 0.0
        for k, seg in enumerate(segments):
            if seg.width_ms > limits.period_ms:
                where = f"segment {k + 1} (t = {t_end:g} s): " if traj.segments is not None else ""
                raise TrajectoryError(
                    f"{where}width {seg.width_ms:g} ms is longer than the period {limits.period_ms:g} ms"
                )
            starts.append(t_end)
            t_end += seg.duration_s
        _check_count(t_end, limits.period_ms / 1000.0)
        return Sampled(
            kind=traj.kind,
            name=traj.name,
            duration_s=t_end,
            t_s=np.zeros(1),
            T_C=np.zeros(0),
            open_loop_width_ms=segments[0].width_ms,
            open_loop_schedule=tuple((s0, seg.width_ms) for s0, seg in zip(starts, segments, strict=True)),
        )
    strain: Array | None = None
    if isinstance(traj, StepsTrajectory):
        holds = np.array([s.hold_s for s in traj.steps])
        t = np.concatenate([[0.0], np.cumsum(holds)[:-1]])
        T = np.array([s.T_C for s in traj.steps])
        duration = float(np.sum(holds))
        _check_temperatures(t, T, limits, traj.allow_fast, continuous=False)
        prev = np.concatenate([[limits.ambient_C], T[:-1]])
        jump = limits.a2_per_s * (T - prev)
        for i in np.nonzero(jump > QUASI_STATIC_HEATING_RATE)[0]:
            warnings.append(
                f"step to {T[i]:g} °C at t = {t[i]:g} s starts heating at about {jump[i]:.2g} °C/s, "
                f"above the quasi-static {QUASI_STATIC_HEATING_RATE:g} °C/s"
            )
        return Sampled(traj.kind, traj.name, duration, t, T, warnings=tuple(warnings))
    if isinstance(traj, PolynomialTrajectory):
        if len(traj.coefficients) - 1 > MAX_POLY_DEGREE:
            raise TrajectoryError(
                f"polynomial of degree {len(traj.coefficients) - 1} is above the limit {MAX_POLY_DEGREE}"
            )
        n = _check_count(traj.duration_s, traj.sample_s)
        t = np.arange(n, dtype=np.float64) * traj.sample_s
        # Check the rate on the samples the controller gets and at their ends.
        values = np.polynomial.polynomial.polyval(np.append(t, traj.duration_s), traj.coefficients)
        duration = traj.duration_s
        t_check = np.append(t, duration)
    else:
        tt = np.asarray(traj.t_s, dtype=np.float64)
        vv = np.asarray(traj.values, dtype=np.float64)
        if len(tt) != len(vv):
            raise TrajectoryError(f"table has {len(tt)} times but {len(vv)} values")
        if tt[0] != 0.0:
            raise TrajectoryError(f"table must start at t = 0 s, starts at {tt[0]:g} s")
        if len(tt) > 1 and np.any(np.diff(tt) <= 0):
            j = int(np.argmax(np.diff(tt) <= 0))
            raise TrajectoryError(f"table times must increase: t = {tt[j + 1]:g} s follows {tt[j]:g} s")
        duration = float(tt[-1]) if len(tt) > 1 else traj.sample_s
        n = _check_count(duration, traj.sample_s)
        t = np.arange(n, dtype=np.float64) * traj.sample_s
        t_check = np.append(t, duration)
        values = np.interp(t_check, tt, vv)
    if not np.all(np.isfinite(values)):
        j = int(np.argmax(~np.isfinite(values)))
        raise TrajectoryError(f"value {values[j]} at t = {t_check[j]:g} s is not a finite number")
    if traj.variable == "strain":
        strain = values[:-1].copy()
        T_all = _strain_to_temperature(t_check, values, limits, traj.allow_fast)
    else:
        T_all = values
    _check_temperatures(t_check, T_all, limits, traj.allow_fast, continuous=True)
    return Sampled(traj.kind, traj.name, float(duration), t, T_all[:-1].copy(), strain=strain)
