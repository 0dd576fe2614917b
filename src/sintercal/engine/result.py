"""What a simulation of N pairs returns (shared by every contact law's driver)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import layout as L


@dataclass
class SimulationResult:
    """Output of :func:`simulate` for N samples at K output times.

    Attributes
    ----------
    times_s : ndarray[K]
        Output times [s] (= completed steps x dt).
    neck_ratio : ndarray[N, K]
        a/R = sqrt(delta / R) [-] with the current mean radius.
    temperature_K : ndarray[N, 2, K]
        Temperatures of particles 1 and 2 [K].
    overlap_m, plastic_overlap_m : ndarray[N, K]
        Overlap delta and plastic overlap delta_p [m].
    regime : ndarray[N, K] of int8
        0 no contact, 1 adhesive (below JKR), 2 visco-elastic, 3 viscous (Frenkel-Pokluda), 4 plastic cap.
    ledger_J : ndarray[N, K, 4]
        Cumulative energy ledger: absorbed, stored, convected, radiated [J].
    status : ndarray[N]
        ``layout.STATUS_*``: 0 ok, 1 state became non-finite, 2 too many adaptive steps, 3 step-size
        underflow, 4 centres crossed (overlap >= 2R); failed samples' rows are NaN.
    fidelity : str
        The model requested (``dynamic``, ``quasistatic`` or ``auto``).
    handover_s : ndarray[N]
        Time [s] from which each sample ran quasi-static: 0 throughout, inf never (dynamic).
    lag : ndarray[N]
        Validity number of the quasi-static part (max over it of the neglected inertial lag over
        the neck radius, an estimate of |delta a/R|); NaN where none ran.
    qs_steps : ndarray[N]
        Adaptive steps of the quasi-static part (0 where none ran).
    neck_temperature_K : ndarray[N, K] or None
        Kinetic law only: the neck temperature that sets the viscosity [K].
    """

    times_s: np.ndarray
    neck_ratio: np.ndarray
    temperature_K: np.ndarray
    overlap_m: np.ndarray
    plastic_overlap_m: np.ndarray
    regime: np.ndarray
    ledger_J: np.ndarray
    status: np.ndarray
    dt: float
    n_steps: int
    law: str
    fidelity: str
    handover_s: np.ndarray
    lag: np.ndarray
    qs_steps: np.ndarray
    neck_temperature_K: np.ndarray | None = None

    @property
    def model(self) -> np.ndarray:
        """Per sample: ``quasistatic``, ``dynamic`` or ``hybrid`` (dynamic, then quasi-static)."""
        h = self.handover_s
        return np.where(h == 0.0, "quasistatic", np.where(np.isfinite(h), "hybrid", "dynamic"))

    @property
    def temperature_C(self) -> np.ndarray:
        return self.temperature_K - 273.15

    @property
    def ledger_residual_J(self) -> np.ndarray:
        """absorbed − (stored + convected + radiated) [J] per sample and row (zero to rounding)."""
        led = self.ledger_J
        return led[..., L.LEDGER_ABSORBED] - led[..., L.LEDGER_STORED] - led[..., L.LEDGER_CONVECTED] \
            - led[..., L.LEDGER_RADIATED]
