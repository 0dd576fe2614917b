"""Doublet ray tracer: validated inputs, seeded beam sampling and one evaluation of e_abs(r).

Conventions (see ``docs/optics.md``):

* argument ``r = δ/(2R)`` with ``δ = 2R − L``; ``−1 ≤ r ≤ 1``;
* beam in the y–z plane, ``angle_deg`` from the *downward bed normal* (default 30°, the reference
  geometry; the paper's "60°" is the same beam measured from the bed plane);
* the central ray passes through the midpoint between the centres; seed rays are uniform in the disc
  of radius R_L perpendicular to the beam with weights ``exp(−2ρ²/R_L²)`` renormalised to sum to 1;
* a branch is dropped below ``threshold_factor / N`` (reference: 0.01/N).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import kernels
from .geometry import DoubletGeometry, doublet_geometry

METHODS = ("exact", "marching")
SAMPLINGS = ("random", "sobol")
#: Independent scrambles used to estimate the standard error of Sobol sampling.
SOBOL_REPLICATES = 8


def _check(name: str, value, ok: bool, expected: str):
    if not ok:
        raise InputError(f"{name} = {value!r} is invalid: expected {expected}")


def _positive_finite(name, value):
    ok = isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0
    _check(name, value, bool(ok), "a finite number > 0")


@dataclass(frozen=True)
class DoubletOptics:
    """Material and beam parameters of a doublet ray-tracing problem (SI units).

    Parameters
    ----------
    radius_m : float
        Original particle radius R (m), > 0.
    refractive_index : float
        Polymer refractive index n (air = 1), > 1.
    attenuation_1_m : float
        Beer–Lambert attenuation coefficient μ (1/m), ≥ 0.
    spot_radius_m : float
        Laser spot radius R_L (m), > 0; the Gaussian is truncated at ρ = R_L.
    angle_deg : float
        Beam angle from the downward bed normal, in the y–z plane (degrees, 0 ≤ θ < 90).
    threshold_factor : float
        A branch is dropped when its energy falls below ``threshold_factor / N`` (reference 0.01).
    """

    radius_m: float
    refractive_index: float
    attenuation_1_m: float
    spot_radius_m: float
    angle_deg: float = 30.0
    threshold_factor: float = 0.01

    def __post_init__(self):
        _positive_finite("radius_m", self.radius_m)
        n = self.refractive_index
        _check("refractive_index", n, isinstance(n, (int, float, np.floating)) and math.isfinite(n) and n > 1.0,
               "a finite number > 1 (the polymer must be optically denser than air)")
        mu = self.attenuation_1_m
        _check("attenuation_1_m", mu, isinstance(mu, (int, float, np.floating)) and math.isfinite(mu) and mu >= 0.0,
               "a finite number >= 0 (1/m)")
        _positive_finite("spot_radius_m", self.spot_radius_m)
        t = self.angle_deg
        _check("angle_deg", t, isinstance(t, (int, float, np.floating)) and math.isfinite(t) and 0.0 <= t < 90.0,
               "an angle from the downward bed normal in [0, 90) degrees")
        f = self.threshold_factor
        _check("threshold_factor", f, isinstance(f, (int, float, np.floating)) and math.isfinite(f) and 0.0 <= f < 1.0,
               "a number in [0, 1)")

    @property
    def miss_overlap_ratio(self) -> float:
        """Overlap ratio ``−R_L/R`` at and below which the beam misses both spheres (e = 0 exactly)."""
        return -self.spot_radius_m / self.radius_m

    @classmethod
    def from_material(cls, material: dict, angle_deg: float | None = None, **kw) -> "DoubletOptics":
        """Build from a material dict of :func:`sintercal.config.loader.load_material`.

        ``angle_deg=None`` takes ``laser.beam_angle_from_normal_deg`` (default 30°).
        """
        try:
            optics, laser = material["optics"], material["laser"]
            args = dict(radius_m=material["radius_m"], refractive_index=optics["refractive_index"],
                        attenuation_1_m=optics["attenuation_coefficient_1_m"],
                        spot_radius_m=laser["spot_radius_m"])
        except (KeyError, TypeError) as exc:
            raise InputError(f"material is missing the optics key {exc}; expected radius_m, "
                             "optics.refractive_index, optics.attenuation_coefficient_1_m, "
                             "laser.spot_radius_m") from None
        if angle_deg is None:
            angle_deg = laser.get("beam_angle_from_normal_deg", 30.0)
        return cls(angle_deg=float(angle_deg), **args, **kw)


@dataclass
class TraceResult:
    """One evaluation of the absorbed fractions at one overlap ratio (all energies are fractions).

    ``e_abs_total + escaped + cut_off = 1`` to round-off; ``cut_off`` is the energy of branches dropped
    in air below the threshold. ``cut_off_inside`` (dropped inside the polymer) is credited to the
    particle, as in the reference, and is included in ``e_abs_*``. Standard errors are Monte-Carlo
    (ratio-estimator for random sampling; spread of independent scrambles for Sobol sampling).
    """

    overlap_ratio: float
    e_abs_particle1: float
    e_abs_particle2: float
    escaped: float
    cut_off: float
    cut_off_inside: float
    std_error: float
    std_error_particle1: float
    std_error_particle2: float
    seconds: float
    n_rays: int
    seed: object  # int, or a list of ints (SeedSequence entropy)
    method: str
    sampling: str
    step_fraction: float
    diagnostics: dict = field(default_factory=dict)

    @property
    def e_abs_total(self) -> float:
        return self.e_abs_particle1 + self.e_abs_particle2

    @property
    def ledger_error(self) -> float:
        """|absorbed + escaped + cut off − 1|."""
        return abs(self.e_abs_total + self.escaped + self.cut_off - 1.0)

    def row(self) -> dict:
        """The CLI/CSV columns."""
        return {"overlap_ratio": self.overlap_ratio, "e_abs_particle1": self.e_abs_particle1,
                "e_abs_particle2": self.e_abs_particle2, "e_abs_total": self.e_abs_total,
                "escaped": self.escaped, "std_error": self.std_error, "seconds": self.seconds}


def validate_overlap(r) -> float:
    """Return ``r`` as float, raising :class:`InputError` unless ``−1 ≤ r ≤ 1``."""
    try:
        rf = float(r)
    except (TypeError, ValueError):
        raise InputError(f"overlap_ratio = {r!r} is invalid: expected a number r = δ/(2R) in [-1, 1]") from None
    _check("overlap_ratio", r, math.isfinite(rf) and -1.0 <= rf <= 1.0,
           "r = δ/(2R) in [-1, 1] (r > 1 would mean the centres have crossed; r < -1 a gap wider than D0)")
    return rf


#: Most seed rays of one trace: all rays are traced at once, about 120 bytes each (start points,
#: weights, per-ray tallies), so 1e7 rays take ~1.2 GB and a few minutes; 1e11 would not fit in memory.
MAX_RAYS = 10_000_000


def validate_rays(n_rays) -> int:
    ok = isinstance(n_rays, (int, np.integer)) and not isinstance(n_rays, bool) and 1 <= n_rays <= MAX_RAYS
    _check("n_rays", n_rays, ok, f"an integer in [1, {MAX_RAYS}] (all rays are held in memory at once)")
    return int(n_rays)


def _disc_from_unit(u: np.ndarray, radius: float) -> np.ndarray:
    """Area-preserving polar map of the unit square onto a disc (ρ < radius)."""
    rho = radius * np.sqrt(u[:, 0])
    phi = 2.0 * np.pi * u[:, 1]
    return np.column_stack((rho * np.cos(phi), rho * np.sin(phi)))


def _entropy(seed):
    """Seed as SeedSequence entropy: a non-negative int or a sequence of them (e.g. [seed, i, level])."""
    try:
        ent = [int(x) for x in seed] if isinstance(seed, (list, tuple, np.ndarray)) else int(seed)
    except (TypeError, ValueError):
        ent = None
    values = ent if isinstance(ent, list) else [ent]
    if ent is None or not values or min(values) < 0:
        raise InputError(f"seed = {seed!r} is invalid: expected a non-negative integer")
    return ent


def sample_beam(n_rays: int, spot_radius_m: float, seed: int, sampling: str = "random"):
    """Seed offsets in the beam disc and their groups (for the Sobol error estimate).

    Returns
    -------
    disc_xy : ndarray (N, 2)
        Offsets (metres) perpendicular to the beam.
    groups : ndarray (N,) int
        Replicate index of each ray (all 0 for random sampling).
    """
    if sampling not in SAMPLINGS:
        raise InputError(f"sampling = {sampling!r} is invalid: expected one of {', '.join(SAMPLINGS)}")
    ss = np.random.SeedSequence(_entropy(seed))
    if sampling == "random":
        u = np.random.Generator(np.random.PCG64(ss)).random((n_rays, 2))
        return _disc_from_unit(u, spot_radius_m), np.zeros(n_rays, dtype=np.int64)
    n_rep = min(SOBOL_REPLICATES, n_rays)
    sizes = np.full(n_rep, n_rays // n_rep)
    sizes[: n_rays % n_rep] += 1
    # imported here: scipy.stats is slow to import (every distribution it defines), and a job
    # that finds its trace in the cache (the fit, the workflow's later runs) never draws rays
    from scipy.stats import qmc

    parts = []
    with warnings.catch_warnings():  # sizes need not be powers of 2; balance is only approximate
        warnings.simplefilter("ignore", UserWarning)
        for child, m in zip(ss.spawn(n_rep), sizes):
            engine = qmc.Sobol(d=2, scramble=True, seed=np.random.Generator(np.random.PCG64(child)))
            parts.append(engine.random(int(m)))
    u = np.concatenate(parts)
    return _disc_from_unit(u, spot_radius_m), np.repeat(np.arange(n_rep), sizes)


def _gaussian_weights(disc_xy: np.ndarray, spot_radius_m: float) -> np.ndarray:
    """Eq. 26 weights ``exp(−2ρ²/R_L²)`` renormalised to sum exactly to 1."""
    w = np.exp(-2.0 * (disc_xy[:, 0] ** 2 + disc_xy[:, 1] ** 2) / spot_radius_m**2)
    return w / w.sum()


def _standard_errors(per_ray: np.ndarray, w: np.ndarray, groups: np.ndarray, sampling: str) -> np.ndarray:
    """Monte-Carlo standard errors of column sums of ``per_ray`` (shape (N, m))."""
    n = per_ray.shape[0]
    if n < 2:
        return np.full(per_ray.shape[1], np.nan)
    total = per_ray.sum(axis=0)
    if sampling == "random":
        # ratio estimator Σ u g / Σ u with self-normalised weights
        dev = per_ray - w[:, None] * total[None, :]
        return np.sqrt(n / (n - 1) * (dev**2).sum(axis=0))
    n_rep = int(groups.max()) + 1
    est = np.empty((n_rep, per_ray.shape[1]))
    for g in range(n_rep):
        sel = groups == g
        est[g] = per_ray[sel].sum(axis=0) / w[sel].sum()
    return est.std(axis=0, ddof=1) / math.sqrt(n_rep)


_COMPILED = set()


def _ensure_compiled(method_code: int) -> None:
    """Run the kernel once on a trivial problem so that timings exclude JIT compilation."""
    if method_code in _COMPILED:
        return
    centres = np.array([[-1e-4, 0.0, 1e-4], [1e-4, 0.0, 1e-4]])
    kernels.trace_rays(np.array([[0.0, 0.0, 3e-4]]), np.array([0.0, 0.0, -1.0]), np.ones(1), centres, 1e-4,
                       1.5, 1e4, 1e-3, method_code, 1e-5, np.array([-2e-4, 2e-4, -1e-4, 1e-4, 3e-4]))
    _COMPILED.add(method_code)


def trace_doublet(overlap_ratio: float, optics: DoubletOptics, n_rays: int = 10_000, seed: int = 0,
                  method: str = "exact", sampling: str = "random", step_fraction: float = 0.1,
                  geometry: DoubletGeometry | None = None) -> TraceResult:
    """Absorbed fractions of the beam in each particle of the doublet at ``r = δ/(2R)``.

    Parameters
    ----------
    overlap_ratio : float
        ``r = δ/(2R)`` in [−1, 1].
    optics : DoubletOptics
        Material and beam parameters.
    n_rays : int
        Number of seed rays N (≥ 1).
    seed : int
        Seed of :class:`numpy.random.SeedSequence`; same seed ⇒ bit-identical result.
    method : {"exact", "marching"}
        Exact union-surface intersection (default) or the reference's fixed-step marching.
    sampling : {"random", "sobol"}
        Uniform random disc points (as the reference) or scrambled Sobol points.
    step_fraction : float
        Marching step as a fraction of the enlarged diameter d' (reference 0.1).
    geometry : DoubletGeometry, optional
        Precomputed geometry (else built from ``overlap_ratio``).

    Returns
    -------
    TraceResult
        ``seconds`` is the wall time of this evaluation (sampling + tracing, compilation excluded).
    """
    r = validate_overlap(overlap_ratio)
    n_rays = validate_rays(n_rays)
    if method not in METHODS:
        raise InputError(f"method = {method!r} is invalid: expected one of {', '.join(METHODS)}")
    if method == "marching":
        ok = isinstance(step_fraction, (int, float)) and math.isfinite(step_fraction) and 0 < step_fraction <= 1
        _check("step_fraction", step_fraction, ok, "a fraction of the enlarged diameter in (0, 1]")
    code = kernels.METHOD_EXACT if method == "exact" else kernels.METHOD_MARCHING
    _ensure_compiled(code)
    geo = geometry or doublet_geometry(r, optics.radius_m, optics.angle_deg)

    t0 = time.perf_counter()
    disc, groups = sample_beam(n_rays, optics.spot_radius_m, seed, sampling)
    w = _gaussian_weights(disc, optics.spot_radius_m)
    starts = geo.seed_points(disc)
    thr = optics.threshold_factor / n_rays
    per_ray, diag = kernels.trace_rays(starts, geo.direction, w, geo.centres, geo.sphere_radius_m,
                                       float(optics.refractive_index), float(optics.attenuation_1_m), thr, code,
                                       step_fraction * geo.enlarged_diameter_m, geo.box)
    seconds = time.perf_counter() - t0

    sums = per_ray.sum(axis=0)
    cols = np.column_stack((per_ray[:, kernels.P1] + per_ray[:, kernels.P2], per_ray[:, kernels.P1],
                            per_ray[:, kernels.P2]))
    se = _standard_errors(cols, w, groups, sampling)
    return TraceResult(
        overlap_ratio=r, e_abs_particle1=float(sums[kernels.P1]), e_abs_particle2=float(sums[kernels.P2]),
        escaped=float(sums[kernels.ESCAPED]), cut_off=float(sums[kernels.CUT_AIR]),
        cut_off_inside=float(sums[kernels.CUT_INSIDE]), std_error=float(se[0]),
        std_error_particle1=float(se[1]), std_error_particle2=float(se[2]), seconds=seconds, n_rays=n_rays,
        seed=_entropy(seed), method=method, sampling=sampling,
        step_fraction=float(step_fraction) if method == "marching" else 0.0,
        diagnostics={"anomalies": int(diag[0]), "stack_overflows": int(diag[1]), "event_cap_hits": int(diag[2]),
                     "events": int(diag[3])},
    )
