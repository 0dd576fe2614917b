"""Batched simulation of the sintering pair: N parameter sets in, arrays out."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from .laws import FIDELITIES, contact_law, run_fidelity
from .result import SimulationResult
from .scene import PairScene, step_count

log = logging.getLogger(__name__)

__all__ = ["FIDELITIES", "SimulationResult", "simulate"]


def simulate(scene: PairScene, values: dict | None = None, n: int | None = None, *,
             law: str | None = None, dt: float | None = None, fidelity: str | None = None,
             rtol: float | None = None) -> SimulationResult:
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
        Override the case's contact law (a name of :data:`sintercal.engine.laws.CONTACT_LAWS`).
    dt : float, optional
        Override the time step [s] of the dynamic model (output steps are rescaled to the same
        times; for convergence checks).
    fidelity : str, optional
        Override the case's ``integration.fidelity``: ``dynamic`` (inertia and damping, velocity
        Verlet), ``quasistatic`` (overdamped pair, adaptive; warns where its criterion fails) or
        ``auto`` (per sample: quasi-static where the criterion allows, otherwise dynamic until the
        last violation has decayed and quasi-static after it; dynamic for the parity law). The
        ``kinetic`` law has no inertia and ignores it.
    rtol : float, optional
        Override the case's ``integration.quasistatic.rtol`` of the adaptive kernels (for
        convergence checks).
    """
    record = contact_law(law or scene.law)
    asked = fidelity or scene.fidelity
    fidelity = run_fidelity(record.name, asked)
    scene = _with_dt(scene, dt)
    if rtol is not None:
        scene = replace(scene, quasistatic={**scene.quasistatic, "rtol": float(rtol)})
    P = scene.matrix(values, n, law=record.name)
    if fidelity != asked and record.note:
        log.info("case %s: fidelity %s -> %s (%s)", scene.case_name, asked, fidelity, record.note)
    if record.heated_dynamic_warning and fidelity == "dynamic" and scene.heat and scene.laser_energy_J > 0:
        log.warning("case %s: %s", scene.case_name, record.heated_dynamic_warning)
    return record.run(scene, P, fidelity)


def _with_dt(scene: PairScene, dt: float | None) -> PairScene:
    """The scene with time step ``dt`` [s]; output steps rescaled to the same times."""
    if dt is None or dt == scene.dt:
        return scene
    ratio = scene.dt / dt
    out_steps = np.rint(scene.out_steps * ratio).astype(np.int64)
    return replace(scene, dt=float(dt), n_steps=max(step_count(scene.end_time_s, dt), int(out_steps[-1])),
                   out_steps=out_steps)
