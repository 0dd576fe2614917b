"""Batched simulation of the sintering pair: N parameter sets in, arrays out."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import SintercalError
from . import layout as L
from .integrator import run_batch
from .scene import PairScene

log = logging.getLogger(__name__)


class SimulationError(SintercalError):
    """A sample's state became non-finite (reported per sample; never silently returned)."""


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
        0 ok, 1 state became non-finite (its rows are NaN).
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

    @property
    def temperature_C(self) -> np.ndarray:
        return self.temperature_K - 273.15

    @property
    def ledger_residual_J(self) -> np.ndarray:
        """absorbed − (stored + convected + radiated) [J] per sample and row (zero to rounding)."""
        led = self.ledger_J
        return led[..., L.LEDGER_ABSORBED] - led[..., L.LEDGER_STORED] - led[..., L.LEDGER_CONVECTED] \
            - led[..., L.LEDGER_RADIATED]


def simulate(scene: PairScene, values: dict | None = None, n: int | None = None, *,
             law: str | None = None, dt: float | None = None) -> SimulationResult:
    """Run N pairs of one scene.

    Parameters
    ----------
    scene : PairScene
        From :func:`sintercal.engine.build_scene`.
    values : dict, optional
        Model-parameter name -> scalar or array[N] (SI); others take the scene's base values.
    n : int, optional
        Number of samples when every value is a scalar.
    law : str, optional
        Override the case's contact law (``mercurydpm``, ``mercurydpm_stable``, ``paper``).
    dt : float, optional
        Override the time step [s] (output steps are rescaled to the same times; for convergence checks).
    """
    law = law or scene.law
    if law not in L.LAWS:
        raise SintercalError(f"unknown contact law {law!r}; known: {sorted(L.LAWS)}")
    if dt is not None and dt != scene.dt:
        from dataclasses import replace

        from .scene import step_count

        ratio = scene.dt / dt
        out_steps = np.rint(scene.out_steps * ratio).astype(np.int64)
        scene = replace(scene, dt=float(dt), n_steps=max(step_count(scene.end_time_s, dt), int(out_steps[-1])),
                        out_steps=out_steps)
    P = scene.matrix(values, n)
    if law == "mercurydpm" and scene.heat and scene.laser_energy_J > 0:
        log.warning("case %s: the explicit mercurydpm delta_p update is stiff at large C1 and is not converged "
                    "at dt = t_c/50 (model.md section 6); use mercurydpm_stable or paper for calibration",
                    scene.case_name)
    r0, dr, e1, e2 = scene.absorption
    neck, t1, t2, delta, dp, regime, ledger, status = run_batch(
        P, L.LAWS[law], scene.dt, scene.n_steps, scene.out_steps, float(r0), float(dr),
        np.ascontiguousarray(e1, dtype=float), np.ascontiguousarray(e2, dtype=float))
    failed = np.flatnonzero(status)
    if failed.size:
        log.warning("case %s: %d of %d samples became non-finite (first: sample %d); their rows are NaN",
                    scene.case_name, failed.size, len(status), failed[0])
    return SimulationResult(
        times_s=scene.times_s, neck_ratio=neck, temperature_K=np.stack([t1, t2], axis=1), overlap_m=delta,
        plastic_overlap_m=dp, regime=regime, ledger_J=ledger, status=status, dt=scene.dt,
        n_steps=scene.n_steps, law=law, fidelity=scene.fidelity)
