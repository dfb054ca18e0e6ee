"""The quantities derived from a row's raw readings, in one place.

The telemetry, the run table (CSV, HDF5 exports, metrics) and the 3D view all
call these, so a wire's strain means the same everywhere:

- model strain: the constitutive model's strain at the measured temperature
  and the rig's load (sim.constitutive, Eqs. 3-6);
- encoder strain: the strain the encoder's angle implies (Eq. 2, then Eq. 1);
- stress: force sensing (backend.calibration.force) inverts the two above;
  its period means live with the telemetry (api.telemetry.StressSensor).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.sim import constitutive, geometry
from smalab.sim.params import RigParams, WireParams

Array = NDArray[np.float64]


def model_strain(T_meas_C: NDArray[Any], rig: RigParams, wire: WireParams) -> Array:
    """The constitutive model's strain at the measured temperature, at the rig's load."""
    return np.asarray(constitutive.strain(T_meas_C, rig.load.sigma_MPa, wire), dtype=np.float64)


def encoder_strain(encoder_counts: NDArray[Any], rig: RigParams, wire: WireParams) -> Array:
    """The encoder's strain (Eqs. 2, 1); NaN without an encoder."""
    return np.asarray(geometry.measured_strain(encoder_counts, rig.encoder, wire), dtype=np.float64)


def strains(
    T_meas_C: NDArray[Any], encoder_counts: NDArray[Any], rig: RigParams, wire: WireParams
) -> tuple[Array, Array]:
    """(model strain, encoder strain), as the telemetry, the run table and the 3D view show them."""
    return model_strain(T_meas_C, rig, wire), encoder_strain(encoder_counts, rig, wire)
