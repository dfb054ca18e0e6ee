"""A headless joint plant: two wires' thermal model and RTDs (sim/rig.py), the joint, its encoder.

The thermal part is `sim.rig.advance` on a two-wire rig, unchanged: Eqs. 8,
11, 12 per 2 ms tick, the RTD's lag, noise, quantisation and 50 Hz
conversions. The joint (sim/joint_model.py) is balanced quasi-statically at
the ticks where a wire is hottest within the block (the end of its on-window)
and at the block's end, so the transformation sees each heating's peak. The
encoder on the joint's axis reads the true angle in whole counts. Energy is
I^2 R per tick the switch is closed (J).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smalab.sim import joint_model, rig
from smalab.sim.joint_model import JointParams, JointState
from smalab.sim.params import RigParams

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointRig:
    """The simulated joint: its mechanics and a two-wire thermal rig (its true_wire is unused)."""

    joint: JointParams = field(default_factory=JointParams)
    thermal_rig: RigParams = field(default_factory=lambda: RigParams(n_wires=2))
    counts_per_rev: int = 4096  # the joint encoder, after quadrature decoding

    def __post_init__(self) -> None:
        if self.thermal_rig.n_wires != 2:
            raise ValueError(f"a joint has two wires; the thermal rig has {self.thermal_rig.n_wires}")
        if self.counts_per_rev < 1:
            raise ValueError("counts_per_rev must be >= 1")

    @property
    def angle_quantum_rad(self) -> float:
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class JointPlantState:
    thermal: rig.PlantState
    joint: JointState


@dataclass(frozen=True)
class JointBlock:
    """What a block of ticks produced (arrays shape (n, 2) per tick; the joint at the block's end)."""

    T_true_C: Array
    T_meas_C: Array
    angle_true_rad: float
    encoder_counts: int
    angle_meas_rad: float  # what the encoder's count stands for
    energy_J: Array  # per wire, this block
    joint: JointState


def initial_state(jr: JointRig) -> JointPlantState:
    """At rest at ambient, both wires as assembled (cold, stress-free, joint at 0)."""
    return JointPlantState(thermal=rig.initial_state(jr.thermal_rig), joint=joint_model.assembled(jr.joint))


def balance_block(
    joint: JointState,
    T_C: Array,
    p: JointParams,
    moment_Nmm: float = 0.0,
    heated: tuple[bool, bool] = (True, True),
) -> JointState:
    """The joint after a block of ticks whose true temperatures are T_C (n, 2): balanced at
    the tick where each wire is hottest (the end of its on-window) and at the block's end.
    A wire not `heated` in the block only cools: its hottest tick is not balanced separately."""
    peaks = {int(np.argmax(T_C[:, w])) for w in (0, 1) if heated[w]}
    ticks = sorted(peaks | {T_C.shape[0] - 1})
    for k in ticks:
        joint = joint_model.equilibrium(joint, float(T_C[k, 0]), float(T_C[k, 1]), p, moment_Nmm)
    return joint


def counts_for(angle_rad: float, jr: JointRig) -> int:
    return round(angle_rad / jr.angle_quantum_rad)


def advance(
    state: JointPlantState,
    jr: JointRig,
    switch: NDArray[np.bool_],
    noise_C: Array,
    moment_Nmm: float = 0.0,
) -> tuple[JointPlantState, JointBlock]:
    """Advance by len(switch) ticks; switch and noise_C are (n, 2) as for sim.rig.advance."""
    thermal, block = rig.advance(state.thermal, jr.thermal_rig, switch, noise_C)
    T = block.T_true_C
    joint = balance_block(state.joint, T, jr.joint, moment_Nmm)
    energy = block.power_A2.sum(axis=0) * jr.thermal_rig.thermal.R_ohm * jr.thermal_rig.tick_s
    out = JointBlock(
        T_true_C=T,
        T_meas_C=block.T_meas_C,
        angle_true_rad=joint.angle_rad,
        encoder_counts=counts_for(joint.angle_rad, jr),
        angle_meas_rad=counts_for(joint.angle_rad, jr) * jr.angle_quantum_rad,
        energy_J=np.asarray(energy, dtype=np.float64),
        joint=joint,
    )
    return JointPlantState(thermal=thermal, joint=joint), out


class JointSim:
    """Owns the joint plant's state and the seeded RTD noise (as sim.rig.SimRig does)."""

    def __init__(self, jr: JointRig, seed: int = 0) -> None:
        self.params = jr
        self._rng = np.random.default_rng(seed)
        self.state = initial_state(jr)

    def step(self, switch: NDArray[np.bool_], moment_Nmm: float = 0.0) -> JointBlock:
        sw = np.asarray(switch, dtype=np.bool_)
        if sw.ndim != 2 or sw.shape[1] != 2:
            raise ValueError(f"switch must be shape (n, 2), got {sw.shape}")
        conv = rig.conversion_ticks(self.params.thermal_rig)
        converted = (self.state.thermal.tick + 1 + np.arange(sw.shape[0])) % conv == 0
        noise = np.zeros(sw.shape)
        noise[converted] = self._rng.standard_normal((int(np.count_nonzero(converted)), 2))
        self.state, block = advance(self.state, self.params, sw, noise, moment_Nmm)
        return block
