"""What a rig, a wire and a controller's knowledge pack into for the batch simulator (cached: once each)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from smalab.backend.control import batch as cb
from smalab.backend.control.controllers import PlantKnowledge
from smalab.sim import batch as sb
from smalab.sim import thermal
from smalab.sim.params import RigParams, WireParams
from smalab.sim.rig import PlantState, encoder_counts, equilibrium_strain, initial_state

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RigArrays:
    """What a rig packs into: computed once per distinct rig of a batch, not per member."""

    plant: Array
    heat: Array
    true_wire: Array
    load: Array
    enc: Array
    start: PlantState
    counts0: float  # the encoder's count at the start, as the headless run's row 0 reads it
    eps0: float  # the true wire's strain at the start


@lru_cache(maxsize=64)
def rig_arrays(rig: RigParams) -> RigArrays:
    start = initial_state(rig)
    return RigArrays(
        plant=sb.plant_vector(rig),
        heat=sb.heating_table(rig),
        true_wire=sb.wire_vector(rig.true_wire),
        load=sb.load_vector(rig.load),
        enc=sb.encoder_vector(rig.encoder),
        start=start,
        counts0=float(encoder_counts(start.T_C, rig)[0]),
        eps0=float(equilibrium_strain(start.T_C, rig.load, rig.true_wire)[0]),
    )


@lru_cache(maxsize=64)
def wire_vector(wire: WireParams) -> Array:
    return sb.wire_vector(wire)


@lru_cache(maxsize=64)
def knowledge_arrays(know: PlantKnowledge) -> tuple[Array, Array, Array]:
    """What the controllers know of the plant (the K_* slots) and the model's rise table."""
    th = know.thermal
    vector = np.array(
        [
            know.ambient_C,
            know.current_A,
            know.current_A**2,
            know.period_ms,
            know.sensor_lag_s,
            th.a2_per_s,
            th.R_ohm,
            th.a1_c1,
            th.a1_k1_per_A2,
            th.a1_c2,
            th.a1_k2_per_A2,
            know.eq13.slope_A2_per_C,
            know.eq13.intercept_A2,
        ]
    )
    assert len(vector) == cb.K_SLOTS
    rise_x, rise_C = thermal.rise_table(th, know.current_A**2)
    return vector, rise_x, rise_C
