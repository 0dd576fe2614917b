"""Sweep of the absorbed fractions e_abs(r) over the overlap range the DEM can reach, with a ray-count
convergence check (the evaluation at each overlap is repeated with 2N rays and an independent seed).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .tracer import DoubletOptics, trace_doublet, validate_overlap, validate_rays

log = logging.getLogger(__name__)

#: Largest accepted change of e_abs (per particle and total) when the number of rays is doubled.
CONVERGENCE_TOL = 0.002


def default_overlap_grid(r_min: float) -> np.ndarray:
    """Overlap ratios for a fit: dense where the beam starts to meet the spheres and near contact.

    Parameters
    ----------
    r_min : float
        Beam-miss limit ``−R_L/R`` (e = 0 at and below it).
    """
    lo = np.linspace(r_min, 0.0, 15)
    # the total jumps by ~0.03 (PA12) within r < 0.008 once a neck exists: resolve that corner
    near = np.array([0.00125, 0.0025, 0.00375, 0.005, 0.00625, 0.0075, 0.01, 0.015])
    mid = np.linspace(0.02, 0.2, 10)
    hi = np.linspace(0.2, 1.0, 17)[1:]
    return np.concatenate((lo, near, mid, hi))


@dataclass
class AbsorptionSweep:
    """e_abs(r) per particle at each overlap ratio, with standard errors and the convergence check."""

    overlap_ratio: np.ndarray
    e_abs_particle1: np.ndarray
    e_abs_particle2: np.ndarray
    std_error: np.ndarray
    escaped: np.ndarray
    cut_off: np.ndarray
    seconds: np.ndarray
    change_on_doubling: np.ndarray  # max |Δ| over (p1, p2, total) between N and 2N rays; NaN if unchecked
    n_rays: int
    method: str
    sampling: str

    @property
    def e_abs_total(self) -> np.ndarray:
        return self.e_abs_particle1 + self.e_abs_particle2

    @property
    def converged(self) -> bool:
        c = self.change_on_doubling
        return bool(np.all(np.isnan(c)) or np.nanmax(c) < CONVERGENCE_TOL)


def sweep_absorption(optics: DoubletOptics, overlaps=None, n_rays: int = 10_000, seed: int = 0,
                     method: str = "exact", sampling: str = "sobol", step_fraction: float = 0.1,
                     check_convergence: bool = True) -> AbsorptionSweep:
    """Evaluate e_abs at each overlap ratio (``r = δ/2R``); optionally repeat with 2N rays.

    Each evaluation gets its own seed ``[seed, i, level]`` (level 0: N rays, 1: 2N rays), so the
    check compares independent estimates and the whole sweep is reproducible from ``seed``.
    The reported curve is the N-ray evaluation.
    """
    n_rays = validate_rays(n_rays)
    r = default_overlap_grid(optics.miss_overlap_ratio) if overlaps is None else np.asarray(overlaps, float)
    if r.ndim != 1 or r.size == 0:
        raise InputError(f"overlaps = {overlaps!r} is invalid: expected a non-empty 1-D list of ratios")
    r = np.array([validate_overlap(x) for x in r])
    m = r.size
    out = {k: np.empty(m) for k in ("p1", "p2", "se", "esc", "cut", "sec")}
    change = np.full(m, np.nan)
    for i, ri in enumerate(r):
        res = trace_doublet(ri, optics, n_rays, [int(seed), i, 0], method, sampling, step_fraction)
        for key, val in zip(out, (res.e_abs_particle1, res.e_abs_particle2, res.std_error, res.escaped,
                                  res.cut_off, res.seconds)):
            out[key][i] = val
        if check_convergence:
            res2 = trace_doublet(ri, optics, 2 * n_rays, [int(seed), i, 1], method, sampling, step_fraction)
            change[i] = max(abs(res2.e_abs_particle1 - res.e_abs_particle1),
                            abs(res2.e_abs_particle2 - res.e_abs_particle2),
                            abs(res2.e_abs_total - res.e_abs_total))
    sweep = AbsorptionSweep(r, out["p1"], out["p2"], out["se"], out["esc"], out["cut"], out["sec"], change,
                            n_rays, method, sampling)
    if check_convergence and not sweep.converged:
        log.warning("e_abs not converged in rays: max change %.4f > %.4f on doubling N=%d", np.nanmax(change),
                    CONVERGENCE_TOL, n_rays)
    return sweep
