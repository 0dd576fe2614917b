"""Physical plausibility of calibrated values: flags a posterior that fits by breaking physics.

A calibration box says what the sampler may try, not what is physical. Two bounds are known
independently of the data:

* **absorbed energy <= irradiated energy**: the laser gain times the traced absorbed fractions
  cannot deliver more than the pulse's E_in to the pair (``absorbed_over_irradiated`` > 1 is an
  effective factor that reconciles the thermometry, not an absorption);
* **convection >= conduction into still gas**: a sphere of radius R in still air loses heat at
  least at Nu = h (2R) / k_gas = 2, i.e. h >= k_gas / R (no flow lowers it).
"""

from __future__ import annotations

import numpy as np

#: air at 1 atm, 250-500 K: k = 0.0263 W/(m K) (T / 300 K)^0.86, within 1 % of tabulated values
AIR_CONDUCTIVITY_300K_W_MK = 0.0263
AIR_CONDUCTIVITY_EXPONENT = 0.86


def air_conductivity_W_mK(temperature_K) -> np.ndarray:
    """Thermal conductivity of air [W/(m K)] at ``temperature_K`` [K] (1 atm)."""
    t = np.asarray(temperature_K, dtype=float)
    return AIR_CONDUCTIVITY_300K_W_MK * (t / 300.0) ** AIR_CONDUCTIVITY_EXPONENT


def conduction_floor_W_m2K(radius_m: float, temperature_K: float) -> float:
    """The smallest convection coefficient [W/(m^2 K)] of a sphere in still air: Nu = 2, h = k/R."""
    return float(air_conductivity_W_mK(temperature_K) / float(radius_m))


def parameter_flags(parameter_model: str | None, q50: float, *, radius_m: float,
                    temperature_K: float) -> list:
    """Flags of one Table-5 row from its posterior median: ``below_conduction_floor`` for a
    convection coefficient under :func:`conduction_floor_W_m2K`, ``absorbed_exceeds_irradiated``
    for an absorbed/irradiated ratio above 1."""
    flags = []
    if parameter_model == "convection" and q50 < conduction_floor_W_m2K(radius_m, temperature_K):
        flags.append("below_conduction_floor")
    if parameter_model == "absorbed_over_irradiated" and q50 > 1.0:
        flags.append("absorbed_exceeds_irradiated")
    return flags
