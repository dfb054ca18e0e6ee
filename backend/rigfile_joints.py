"""The cannula in a rig file: `[[joint]]` sections (issue 11 §4; fields in docs/hardware.md).

1 to 4 joints in series, base to tip. Each names the two wires of its
antagonistic pair by their index in the rig's `[[wires]]` (wire a bends the
joint toward positive angles, wire b toward negative), the straight segment
after it (mm), its angle range (deg) and its angle sensor: an encoder on a
counter channel with its counts per degree, or a camera. A wire belongs to at
most one joint. A rig without `[[joint]]` is a rig of single wires, as before.

Each problem is refused with the file's line and the field
("rigs/x.toml line 31, joint[1].wires: wire 1 is already in joint 0"): the
cross-joint checks raise a ValidationError located at the joint's field, which
`tomlfile.parse_toml` turns into the line.

`cannula_of` builds what the planner and the kinematics take
(`backend/planning/`) from the parsed rig; the instrument's joint runs
(backend/instrument/joint_service.py) and the sim driver (`RigParams.joints`,
backend/rigfile.py) take theirs from it (docs/joints.md, "Joint runs").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from smalab.backend.planning.kinematics import MAX_JOINTS, Cannula
from smalab.backend.planning.quasi_static import PlantLimits
from smalab.sim.joint_model import JointParams

if TYPE_CHECKING:
    from smalab.backend.rigfile_sections import RigFile

MAX_COUNTER_CHANNEL = 7  # the Sensoray 626 has 6 counters (0-5); a serial board up to 8


class JointSection(BaseModel):
    """One `[[joint]]`: its wire pair, segment, range and angle sensor."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = Field("", max_length=60)  # "" names it "joint k"
    wires: tuple[StrictInt, StrictInt]  # (a, b): indices into [[wires]]; a bends the joint toward + angles
    segment_mm: float = Field(ge=0.0, le=1000.0)  # the straight segment after the joint, mm
    range_deg: tuple[float, float] = (-35.0, 35.0)  # lowest, highest angle, deg
    mount: float = Field(0.5, gt=0.0, lt=1.0)  # each wire's neutral strain share (sim/joint_model.py)
    sensor: Literal["encoder", "camera"] = "encoder"
    encoder_channel: int | None = Field(None, ge=0, le=MAX_COUNTER_CHANNEL, strict=True)  # its counter
    counts_per_deg: float | None = Field(None, gt=0.0)  # the encoder's counts per joint degree

    @field_validator("wires")
    @classmethod
    def _two_wires(cls, wires: tuple[int, int]) -> tuple[int, int]:
        if min(wires) < 0:
            raise ValueError(f"wire indices are >= 0, got {list(wires)}")
        if wires[0] == wires[1]:
            raise ValueError(f"a joint's two wires must differ, got {list(wires)}")
        return wires

    @field_validator("range_deg")
    @classmethod
    def _range(cls, r: tuple[float, float]) -> tuple[float, float]:
        if not r[0] < r[1]:
            raise ValueError(f"the lowest angle must be below the highest, got {list(r)}")
        return r

    @model_validator(mode="after")
    def _sensor(self) -> JointSection:
        if self.sensor == "encoder":
            for field in ("encoder_channel", "counts_per_deg"):
                if getattr(self, field) is None:
                    raise _located((field,), f'sensor "encoder" needs {field}')
        else:
            for field in ("encoder_channel", "counts_per_deg"):
                if getattr(self, field) is not None:
                    raise _located((field,), f'{field} is for sensor "encoder"; this joint\'s is "camera"')
        return self


def _located(loc: tuple[str | int, ...], message: str) -> ValidationError:
    """A ValidationError at `loc` (pydantic keeps it, so the rig file's line is found)."""
    return ValidationError.from_exception_data(
        "RigFile",
        [InitErrorDetails(type=PydanticCustomError("rig_joint", message), loc=loc, input=None)],
    )


def check_joints(f: RigFile) -> None:
    """The checks across joints and wires (raises a ValidationError at the joint's field)."""
    if len(f.joint) > MAX_JOINTS:
        raise _located(
            ("joint", MAX_JOINTS), f"a cannula has 1 to {MAX_JOINTS} joints; this file has {len(f.joint)}"
        )
    named: dict[str, int] = {}
    for j, joint in enumerate(f.joint):
        name = joint.name or f"joint {j}"
        if name in named:
            raise _located(("joint", j, "name"), f"joint name {name!r} is already joint {named[name]}'s")
        named[name] = j
    owner: dict[int, int] = {}
    counters = {w.counter_channel for w in f.wires if w.counter_channel is not None}
    encoders: dict[int, int] = {}
    wire = f.wire.params()
    for j, joint in enumerate(f.joint):
        for w in joint.wires:
            if w >= len(f.wires):
                raise _located(
                    ("joint", j, "wires"),
                    f"wire {w} is not one of the rig's wires (0 to {len(f.wires) - 1}, its [[wires]])",
                )
            if w in owner:
                raise _located(("joint", j, "wires"), f"wire {w} is already in joint {owner[w]}")
            owner[w] = j
        lo, hi = JointParams(wire, wire, joint.mount).range_deg
        if joint.range_deg[0] < lo or joint.range_deg[1] > hi:
            raise _located(
                ("joint", j, "range_deg"),
                f"{list(joint.range_deg)} is beyond what the wires can bend: {lo:.1f} to {hi:.1f}° "
                f"(length {wire.length_cm:g} cm, arc radius {wire.r0_cm:g} cm, mount {joint.mount:g})",
            )
        ch = joint.encoder_channel
        if ch is not None:
            if ch in encoders:
                raise _located(
                    ("joint", j, "encoder_channel"), f"counter {ch} is already joint {encoders[ch]}'s encoder"
                )
            if ch in counters:
                raise _located(
                    ("joint", j, "encoder_channel"), f"counter {ch} is a [[wires]] entry's counter_channel"
                )
            _check_driver_encoder(f, j, ch)
            encoders[ch] = j


S626_COUNTERS = 6  # the Sensoray 626's counter channels, 0-5 (comedi's s626 driver)


def _check_driver_encoder(f: RigFile, j: int, ch: int) -> None:
    """A joint's encoder_channel as the rig's driver has it. The serial board's channel count and
    its encoder inputs are checked when it answers HELLO (hardware/serial_driver.py)."""
    loc = ("joint", j, "encoder_channel")
    if f.driver == "s626" and ch >= S626_COUNTERS:
        raise _located(loc, f"the Sensoray 626 has counters 0 to {S626_COUNTERS - 1}; got {ch}")
    if f.driver == "serial" and f.has_encoder:
        for w, wire in enumerate(f.wires):
            if wire.channel == ch:
                raise _located(
                    loc,
                    f"board channel {ch}'s encoder input is wire {w}'s strain encoder (has_encoder = true): "
                    "set has_encoder = false, or put the joint's encoder on a channel no wire uses",
                )


@dataclass(frozen=True)
class AngleSensor:
    kind: Literal["encoder", "camera"]
    channel: int | None = None  # the encoder's counter
    counts_per_deg: float | None = None


@dataclass(frozen=True)
class CannulaRig:
    """A rig's joints as the planner (backend/planning/) and the kinematics take them."""

    names: tuple[str, ...]
    pairs: tuple[tuple[int, int], ...]  # each joint's (wire a, wire b), rig wire indices
    joints: tuple[JointParams, ...]  # for planner.plan_joint / period_fit.plan_joints
    cannula: Cannula  # for kinematics.tip_pose / solve_path
    sensors: tuple[AngleSensor, ...]
    plant: PlantLimits
    period_ms: float


def cannula_of(f: RigFile) -> CannulaRig | None:
    """The rig's cannula, or None for a rig without [[joint]] sections."""
    if not f.joint:
        return None
    wire = f.wire.params()
    return CannulaRig(
        names=tuple(j.name or f"joint {k}" for k, j in enumerate(f.joint)),
        pairs=tuple(j.wires for j in f.joint),
        joints=tuple(JointParams(wire, wire, j.mount) for j in f.joint),
        cannula=Cannula(
            segments_mm=tuple(j.segment_mm for j in f.joint),
            bend_mm=(10.0 * wire.length_cm,) * len(f.joint),
            ranges_deg=tuple(j.range_deg for j in f.joint),
        ),
        sensors=tuple(AngleSensor(j.sensor, j.encoder_channel, j.counts_per_deg) for j in f.joint),
        plant=PlantLimits(
            ambient_C=f.ambient_C,
            current_A=f.supply_current_A,
            duty_max=f.limits.duty_limit,
            thermal=f.thermal.params(),
        ),
        period_ms=f.period_ms,
    )


def all_wires_in_joints(f: RigFile) -> bool:
    """Every wire of the rig has an antagonist (a bias that straightens it as it cools)."""
    paired = {w for j in f.joint for w in j.wires}
    return bool(f.joint) and paired == set(range(len(f.wires)))
