"""Piecewise-polynomial fit of the absorbed fractions e_abs(r), r = δ/(2R), for use inside the DEM.

Model, per particle, with knots ``r_min = b_0 < b_1 < … < b_P = 1``::

    e(r) = 0                                        r ≤ r_min = −R_L/R  (the beam misses)
    e(r) = c_i + Σ_j a_ij x_i^j,  x_i = (r − b_i)/(b_{i+1} − b_i)   b_i < r ≤ b_{i+1}
    e(r) = e(1)                                     r > 1               (the coalesced plateau)

with ``c_0 = 0`` (e = 0 exactly at the miss limit) and ``c_{i+1} = c_i + Σ_j a_ij`` (continuous at
every knot), clipped to [0, 1]. The curve bends sharply at contact (the PA12 total climbs by 0.03
within 0 < r < 0.008) and, for PA12, again where it joins the plateau (r ≈ 0.45); the interior knots
(one to three, from :func:`_candidate_knots`) and the degree of each piece are chosen by exact
leave-one-out cross-validation, and the last piece may be constant.
The geometry is mirror-symmetric (x → −x, the beam lies in the y–z plane), so p1 = p2 in expectation;
the default fit uses the per-particle mean for both particles, halving the Monte-Carlo noise.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

#: Argument convention of every fit and table in sintercal.
ARGUMENT = "overlap_ratio = delta/(2R) = 1 - L/(2R) (delta = 2R - L, L centre distance, R original radius)"
#: Candidate degrees of the first (rise), middle and last (plateau) pieces.
DEGREES_FIRST = tuple(range(2, 9))
DEGREES_MIDDLE = tuple(range(1, 9))
DEGREES_LAST = tuple(range(0, 5))


def _blocks(r: np.ndarray, knots: np.ndarray, max_degrees) -> list[np.ndarray]:
    """Per piece i, the columns for its coefficients a_i1..a_i,dmax; continuity is built in.

    A point in piece i sees x_i^j for its own piece and 1 (the full increment) for every earlier one.
    """
    piece = np.clip(np.searchsorted(knots, r, side="left") - 1, 0, len(max_degrees) - 1)
    out = []
    for i, d in enumerate(max_degrees):
        x = (r - knots[i]) / (knots[i + 1] - knots[i])
        powers = x[:, None] ** np.arange(1, d + 1)[None, :]
        out.append(np.where((piece == i)[:, None], powers, (piece > i)[:, None].astype(float)))
    return out


def loo_residuals(a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact leave-one-out residuals of linear least squares without refitting: e_i / (1 − h_ii).

    Deleting row i of a full-rank least-squares problem changes its prediction at x_i by
    h_ii e_i / (1 − h_ii) (Sherman–Morrison), so the leave-one-out residual is the ordinary residual
    e_i = y_i − a_i·θ divided by 1 − h_ii, with h_ii = ‖q_i‖² the leverage (diagonal of the hat
    matrix a (aᵀa)⁻¹ aᵀ = q qᵀ from the thin QR factorisation a = q r). One factorisation replaces
    n refits.

    Parameters
    ----------
    a : ndarray (..., n, p)
        Design matrices (a stack of models sharing the data y), full column rank.
    y : ndarray (n,)
        Observations.

    Returns
    -------
    loo : ndarray (..., n)
        Leave-one-out residuals (±inf where a point has leverage 1: it alone fixes a coefficient).
    coef : ndarray (..., p)
        Least-squares coefficients of the full fit.
    leverage : ndarray (..., n)
        h_ii.
    """
    return _loo_from_qr(a, *np.linalg.qr(a), y)


def _loo_from_qr(a, q, rr, y):
    with np.errstate(divide="ignore", invalid="ignore"):  # singular r: caught by the callers' rank test
        coef = np.linalg.solve(rr, np.swapaxes(q, -1, -2) @ y[:, None])[..., 0]
        res = y - (a @ coef[..., None])[..., 0]
        h = np.einsum("...ij,...ij->...i", q, q)
        return res / (1.0 - h), coef, h


def _loo_rms(a: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    """Least squares with the exact leave-one-out residuals e_i/(1 − h_ii); returns (LOO RMS, coef)."""
    q, rr = np.linalg.qr(a)
    coef = np.linalg.solve(rr, q.T @ y) if np.all(np.abs(np.diag(rr)) > 1e-12) else np.linalg.lstsq(a, y, rcond=None)[0]
    res = y - a @ coef
    h = np.einsum("ij,ij->i", q, q)
    if np.any(h > 1.0 - 1e-9):
        return np.inf, coef
    return float(np.sqrt(np.mean((res / (1.0 - h)) ** 2))), coef


def _loo_rms_stack(a: np.ndarray, targets) -> np.ndarray:
    """LOO RMS of every model in the stack ``a[m, n, p]``, pooled over the targets as the search pools it.

    Models that are numerically rank deficient (|r_jj| ≤ 1e-12) take the single-model path of
    :func:`_loo_rms`, whose least-squares fallback handles them.
    """
    q, rr = np.linalg.qr(a)
    cvs = []
    for y in targets:
        loo, _, h = _loo_from_qr(a, q, rr, y)
        cv = np.sqrt(np.mean(loo**2, axis=-1))
        cv[np.any(h > 1.0 - 1e-9, axis=-1)] = np.inf
        cvs.append(cv)
    cv = np.sqrt(np.mean(np.square(cvs), axis=0))
    diag = np.abs(np.diagonal(rr, axis1=-2, axis2=-1))
    for m in np.flatnonzero(np.any(diag <= 1e-12, axis=-1)):
        cv[m] = np.sqrt(np.mean(np.square([_loo_rms(a[m], y)[0] for y in targets])))
    return np.where(np.isnan(cv), np.inf, cv)


def _piece_coefficients(theta: np.ndarray, degrees) -> np.ndarray:
    """(P, dmax+1) ascending coefficients per piece, constants from continuity, zero-padded."""
    dmax = max(degrees)
    out = np.zeros((len(degrees), dmax + 1))
    c, k = 0.0, 0
    for i, d in enumerate(degrees):
        a = theta[k:k + d]
        k += d
        out[i, 0] = c
        out[i, 1:d + 1] = a
        c = c + a.sum()
    return out


@dataclass
class AbsorptionFit:
    """Fitted absorbed fractions per particle as functions of ``r = δ/(2R)``.

    Attributes
    ----------
    argument : str
        The argument convention (``δ/(2R)``; MercuryDPM's drivers used a/R by mistake).
    knots : ndarray (P+1,)
        ``r_min = −R_L/R``, the interior breakpoints, 1.0.
    coef : ndarray (2, P, dmax+1)
        Ascending coefficients of each piece in its local variable ``x_i ∈ [0, 1]`` for particle 1
        (row 0) and particle 2 (row 1).
    degrees : ndarray (P,) int
        Degree of each piece.
    rms_error : float
        RMS of the fit residuals against the traced curve (both particles pooled).
    cv_rms_error : float
        Leave-one-out RMS error of the chosen model (its prediction error).
    max_abs_error : float
        Largest |residual|.
    r_data, e1_data, e2_data, std_error_data : ndarray
        The traced curve the fit was made from (may be empty).
    meta : dict
        Scalars/strings: material, method, sampling, n_rays, seed, angle_deg, convergence.
    """

    knots: np.ndarray
    coef: np.ndarray
    degrees: np.ndarray
    rms_error: float
    cv_rms_error: float
    max_abs_error: float
    r_data: np.ndarray = field(default_factory=lambda: np.empty(0))
    e1_data: np.ndarray = field(default_factory=lambda: np.empty(0))
    e2_data: np.ndarray = field(default_factory=lambda: np.empty(0))
    std_error_data: np.ndarray = field(default_factory=lambda: np.empty(0))
    meta: dict = field(default_factory=dict)
    argument: str = ARGUMENT

    @property
    def r_min(self) -> float:
        """Beam-miss limit −R_L/R: e = 0 at and below it."""
        return float(self.knots[0])

    @property
    def r_max(self) -> float:
        return 1.0

    @property
    def breakpoints(self) -> np.ndarray:
        """Interior knots."""
        return np.asarray(self.knots[1:-1])

    def _eval_one(self, r: np.ndarray, row: int) -> np.ndarray:
        rc = np.minimum(r, 1.0)  # above full coalescence: the value at r = 1 (plateau)
        out = np.zeros_like(rc)
        live = rc > self.knots[0]
        piece = np.clip(np.searchsorted(self.knots, rc[live], side="left") - 1, 0, len(self.degrees) - 1)
        x = (rc[live] - self.knots[piece]) / (self.knots[piece + 1] - self.knots[piece])
        c = self.coef[row][piece]  # (n, dmax+1)
        val = c[:, -1]
        for j in range(c.shape[1] - 2, -1, -1):  # Horner
            val = val * x + c[:, j]
        out[live] = val
        return np.clip(out, 0.0, 1.0)

    def evaluate(self, r) -> tuple[np.ndarray, np.ndarray]:
        """Absorbed fractions (e_abs of particle 1, of particle 2) at ``r = δ/(2R)`` (vectorised).

        0 for ``r ≤ r_min`` (the beam misses), the value at r = 1 for ``r > 1``; NaN input stays NaN.
        """
        r = np.asarray(r, dtype=float)
        shape = r.shape
        flat = r.ravel()
        nan = np.isnan(flat)
        safe = np.where(nan, -np.inf, flat)
        e1, e2 = self._eval_one(safe, 0), self._eval_one(safe, 1)
        e1[nan] = e2[nan] = np.nan
        return e1.reshape(shape), e2.reshape(shape)

    def tabulate(self, n_points: int = 2001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r_grid, e1, e2)`` on a uniform grid from ``r_min`` to 1.0 (for linear interpolation)."""
        if not isinstance(n_points, (int, np.integer)) or n_points < 2:
            raise InputError(f"n_points = {n_points!r} is invalid: expected an integer >= 2")
        grid = np.linspace(self.r_min, 1.0, int(n_points))
        e1, e2 = self.evaluate(grid)
        return grid, e1, e2

    def residuals(self) -> tuple[np.ndarray, np.ndarray]:
        """Traced minus fitted values at the data points, per particle."""
        f1, f2 = self.evaluate(self.r_data)
        return self.e1_data - f1, self.e2_data - f2

    def to_dict(self) -> dict:
        """Plain arrays and scalars (HDF5-ready; no pickling)."""
        d = {"argument": self.argument, "knots": np.asarray(self.knots, float), "coef": np.asarray(self.coef, float),
             "degrees": np.asarray(self.degrees, np.int64), "rms_error": float(self.rms_error),
             "cv_rms_error": float(self.cv_rms_error), "max_abs_error": float(self.max_abs_error),
             "r_data": np.asarray(self.r_data, float), "e1_data": np.asarray(self.e1_data, float),
             "e2_data": np.asarray(self.e2_data, float), "std_error_data": np.asarray(self.std_error_data, float)}
        for k, v in self.meta.items():
            d[f"meta_{k}"] = v
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "AbsorptionFit":
        """Inverse of :meth:`to_dict` (also accepts values read back from HDF5)."""
        def scalar(v):
            v = v.item() if isinstance(v, np.ndarray) and v.ndim == 0 else v
            if isinstance(v, np.generic):
                v = v.item()
            return v.decode() if isinstance(v, bytes) else v
        try:
            meta = {k[5:]: scalar(v) for k, v in d.items() if k.startswith("meta_")}
            return cls(knots=np.asarray(d["knots"], float), coef=np.asarray(d["coef"], float),
                       degrees=np.asarray(d["degrees"], np.int64), rms_error=float(scalar(d["rms_error"])),
                       cv_rms_error=float(scalar(d["cv_rms_error"])), max_abs_error=float(scalar(d["max_abs_error"])),
                       r_data=np.asarray(d.get("r_data", []), float), e1_data=np.asarray(d.get("e1_data", []), float),
                       e2_data=np.asarray(d.get("e2_data", []), float),
                       std_error_data=np.asarray(d.get("std_error_data", []), float), meta=meta,
                       argument=str(scalar(d.get("argument", ARGUMENT))))
        except KeyError as exc:
            raise InputError(f"absorption fit dict is missing key {exc}") from None


def _candidate_knots(r_min: float):
    """Interior-knot sets: a knot near contact, optionally one where the plateau begins; or knots at
    contact and at the end of the steep rise just after it (0 < r < 0.01), optionally the plateau's."""
    for b1 in (0.5 * r_min, 0.25 * r_min, 0.0, 0.005, 0.0075, 0.01, 0.02, 0.05):
        for b2 in (None, 0.3, 0.45, 0.6):
            yield (b1,) if b2 is None else (b1, b2)
    for corner in (0.005, 0.0075, 0.01):
        yield (0.0, corner)
        yield (0.0, corner, 0.45)


def fit_absorption_curve(r, e1, e2, r_min: float, std_error=None, symmetric: bool = True,
                         knot_sets=None, meta: dict | None = None) -> AbsorptionFit:
    """Fit the continuous piecewise polynomial to a traced curve; choose knots and degrees by LOO CV.

    Parameters
    ----------
    r, e1, e2 : array_like
        Overlap ratios ``δ/(2R)`` and absorbed fractions of particles 1 and 2.
    r_min : float
        Beam-miss limit (−R_L/R); points at or below it are not fitted (e = 0 there by construction).
    std_error : array_like, optional
        Standard error of the total at each point (stored only).
    symmetric : bool
        Fit the per-particle mean for both particles (the configuration is mirror-symmetric).
    knot_sets : iterable of tuples, optional
        Candidate interior knots (default :func:`_candidate_knots`).
    """
    r = np.asarray(r, float)
    e1, e2 = np.asarray(e1, float), np.asarray(e2, float)
    if not (r.shape == e1.shape == e2.shape) or r.ndim != 1:
        raise InputError("r, e1 and e2 must be 1-D arrays of the same length")
    keep = r > r_min + 1e-12
    rk = r[keep]
    targets = [(e1[keep] + e2[keep]) / 2.0] if symmetric else [e1[keep], e2[keep]]
    best = None  # (cv, knots, degrees): the first model of least LOO RMS in enumeration order
    # LOO errors closer than rounding are ties: data a model reproduces exactly leave every
    # candidate that contains it at ~1e-16, and the order of the rounding decides nothing
    tie = 1e-12 * max(float(np.max(np.abs(y))) for y in targets)
    for inner in (knot_sets if knot_sets is not None else _candidate_knots(r_min)):
        knots = np.array([r_min, *inner, 1.0])
        if np.any(np.diff(knots) <= 0):
            continue
        counts = np.histogram(rk, bins=knots)[0]
        pools = [DEGREES_FIRST] + [DEGREES_MIDDLE] * (len(inner) - 1) + [DEGREES_LAST if len(inner) > 1 else DEGREES_MIDDLE]
        blocks = _blocks(rk, knots, [max(p) for p in pools])
        by_width = {}  # models with equal column counts are factorised as one stack
        for degrees in itertools.product(*pools):
            if any(d > n - 1 for d, n in zip(degrees, counts)) or sum(degrees) >= rk.size - 2:
                continue
            by_width.setdefault(sum(degrees), []).append(degrees)
        for models in by_width.values():
            stack = np.stack([np.hstack([b[:, :d] for b, d in zip(blocks, degrees)]) for degrees in models])
            for cv, degrees in zip(_loo_rms_stack(stack, targets), models):
                # ties go to the model enumerated first, as in a one-by-one search
                if (best is None or cv < best[0] - tie
                        or (abs(cv - best[0]) <= tie and knots is best[1] and degrees < best[2])):
                    best = (float(cv), knots, degrees, blocks)
    if best is None:
        raise InputError(f"too few points above r_min = {r_min} to fit e_abs(r): {rk.size}")
    _, knots, degrees, blocks = best
    a = np.hstack([b[:, :d] for b, d in zip(blocks, degrees)])
    cvs, thetas = zip(*(_loo_rms(a, y) for y in targets))
    cv = float(np.sqrt(np.mean(np.square(cvs))))
    coefs = [_piece_coefficients(th, degrees) for th in thetas]
    coef = np.array(coefs * 2 if symmetric else coefs)
    fit = AbsorptionFit(knots=knots, coef=coef, degrees=np.array(degrees, np.int64), rms_error=0.0,
                        cv_rms_error=cv, max_abs_error=0.0, r_data=r, e1_data=e1, e2_data=e2,
                        std_error_data=(np.asarray(std_error, float) if std_error is not None else np.full(r.size, np.nan)),
                        meta=dict(meta or {}, symmetric=int(symmetric)))
    res = np.concatenate(fit.residuals())
    fit.rms_error = float(np.sqrt(np.mean(res**2)))
    fit.max_abs_error = float(np.max(np.abs(res)))
    return fit


def absorption_fit_for_material(material: dict, n_rays: int = 10_000, seed: int = 0, method: str = "exact",
                                angle_deg: float | None = None, sampling: str = "sobol", overlaps=None,
                                check_convergence: bool = True) -> AbsorptionFit:
    """Trace e_abs(r) over the DEM's overlap range for a material and fit it (a few seconds).

    Parameters
    ----------
    material : dict
        From :func:`sintercal.config.loader.load_material` (radius, optics, laser).
    n_rays : int
        Seed rays per evaluation (each is re-checked with 2N rays when ``check_convergence``).
    seed : int
        Root seed; the sweep is bit-reproducible from it.
    method : {"exact", "marching"}
    angle_deg : float, optional
        Beam angle from the downward bed normal; default from the material (30°).
    sampling : {"sobol", "random"}
    overlaps : array_like, optional
        Overlap ratios to trace (default :func:`sintercal.optics.sweep.default_overlap_grid`).

    Returns
    -------
    AbsorptionFit
        With the traced curve in ``r_data``/``e1_data``/``e2_data`` and provenance in ``meta``.
    """
    from .sweep import sweep_absorption
    from .tracer import DoubletOptics

    if not isinstance(material, dict):
        raise InputError(f"material = {material!r} is invalid: expected a dict from load_material()")
    optics = DoubletOptics.from_material(material, angle_deg=angle_deg)
    t0 = time.perf_counter()
    sw = sweep_absorption(optics, overlaps, n_rays, seed, method, sampling, check_convergence=check_convergence)
    meta = {"material": str(material.get("name", "")), "method": method, "sampling": sampling,
            "n_rays": int(n_rays), "seed": int(seed), "angle_deg": float(optics.angle_deg),
            "radius_m": float(optics.radius_m), "spot_radius_m": float(optics.spot_radius_m),
            "refractive_index": float(optics.refractive_index), "attenuation_1_m": float(optics.attenuation_1_m),
            "max_change_on_doubling": float(np.nanmax(sw.change_on_doubling)) if check_convergence else float("nan"),
            "converged": int(sw.converged), "sweep_seconds": float(time.perf_counter() - t0)}
    return fit_absorption_curve(sw.overlap_ratio, sw.e_abs_particle1, sw.e_abs_particle2, optics.miss_overlap_ratio,
                                std_error=sw.std_error, meta=meta)
