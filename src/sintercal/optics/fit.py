"""Piecewise-polynomial fit of the absorbed fractions e_abs(r), r = δ/(2R), for use inside the DEM.

Model, per particle::

    e(r) = 0                                   r ≤ r_min = −R_L/R  (the beam misses)
    e(r) = P_low((r − r_b)/(r_b − r_min))      r_min < r ≤ r_b     (P_low(−1) = 0 exactly)
    e(r) = P_high((r − r_b)/(1 − r_b))         r_b < r ≤ 1         (P_low(0) = P_high(0): continuous)
    e(r) = e(1)                                r > 1               (the coalesced plateau)

clipped to [0, 1]. Degrees and the breakpoint r_b are chosen by leave-one-out cross-validation.
The geometry is mirror-symmetric (x → −x, the beam lies in the y–z plane), so p1 = p2 in expectation;
the default fit uses the per-particle mean for both particles, halving the Monte-Carlo noise.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

#: Argument convention of every fit and table in sintercal.
ARGUMENT = "overlap_ratio = delta/(2R) = 1 - L/(2R) (delta = 2R - L, L centre distance, R original radius)"
DEGREES = tuple(range(1, 9))


def _basis(x: np.ndarray, deg: int, low: bool) -> np.ndarray:
    """Columns x^1..x^deg; on the low piece shifted by (−1)^j so that P_low(−1) = c0 − c0 = 0 (see below)."""
    j = np.arange(1, deg + 1)
    cols = x[:, None] ** j[None, :]
    if low:
        cols = cols - (-1.0) ** j[None, :]
    return cols


def _design(r, r_min, r_b, d_lo, d_hi):
    """Design matrix for parameters (a_1..a_dlo, b_1..b_dhi) with c0 = −Σ a_j (−1)^j eliminated.

    P_low(x) = c0 + Σ a_j x^j with P_low(−1) = 0 gives P_low(x) = Σ a_j (x^j − (−1)^j) and
    P_high(x) = c0 + Σ b_j x^j = −Σ a_j (−1)^j + Σ b_j x^j.
    """
    lo = r <= r_b
    a = np.zeros((r.size, d_lo + d_hi))
    xl = (r[lo] - r_b) / (r_b - r_min)
    xh = (r[~lo] - r_b) / (1.0 - r_b)
    a[lo, :d_lo] = _basis(xl, d_lo, True)
    a[~lo, :d_lo] = -((-1.0) ** np.arange(1, d_lo + 1))[None, :]
    a[~lo, d_lo:] = _basis(xh, d_hi, False)
    return a


def _loo_rms(a: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    """Least squares with the exact leave-one-out residuals e_i/(1 − h_ii); returns (LOO RMS, coef)."""
    q, rr = np.linalg.qr(a)
    coef = np.linalg.lstsq(rr, q.T @ y, rcond=None)[0]
    res = y - a @ coef
    h = np.einsum("ij,ij->i", q, q)
    if np.any(h > 1.0 - 1e-9):
        return np.inf, coef
    return float(np.sqrt(np.mean((res / (1.0 - h)) ** 2))), coef


def _coefficients(theta: np.ndarray, d_lo: int) -> tuple[np.ndarray, np.ndarray]:
    """Full polynomial coefficients (ascending, including c0) of both pieces."""
    a, b = theta[:d_lo], theta[d_lo:]
    c0 = -np.sum(a * (-1.0) ** np.arange(1, d_lo + 1))
    return np.concatenate(([c0], a)), np.concatenate(([c0], b))


@dataclass
class AbsorptionFit:
    """Fitted absorbed fractions per particle as functions of ``r = δ/(2R)``.

    Attributes
    ----------
    argument : str
        The argument convention (``δ/(2R)``; MercuryDPM's drivers used a/R by mistake).
    r_min, r_break : float
        Beam-miss limit −R_L/R (e = 0 at and below) and the breakpoint of the two pieces.
    coef_low, coef_high : ndarray (2, ·)
        Ascending coefficients of the low and high pieces for particle 1 (row 0) and 2 (row 1), in the
        scaled variables of the module docstring.
    rms_error : float
        RMS of the fit residuals against the traced curve (per particle, both particles pooled).
    cv_rms_error : float
        Leave-one-out RMS error of the chosen model (its prediction error).
    max_abs_error : float
        Largest |residual|.
    r_data, e1_data, e2_data, std_error_data : ndarray
        The traced curve the fit was made from (may be empty).
    meta : dict
        Scalars/strings: material, method, sampling, n_rays, seed, angle_deg, convergence.
    """

    r_min: float
    r_break: float
    coef_low: np.ndarray
    coef_high: np.ndarray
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
    def r_max(self) -> float:
        return 1.0

    @property
    def degrees(self) -> tuple[int, int]:
        return self.coef_low.shape[1] - 1, self.coef_high.shape[1] - 1

    def _eval_one(self, r: np.ndarray, row: int) -> np.ndarray:
        rb, r0 = self.r_break, self.r_min
        rc = np.minimum(r, 1.0)  # above full coalescence: the value at r = 1 (plateau)
        out = np.zeros_like(rc)
        lo = (rc > r0) & (rc <= rb)
        hi = rc > rb
        out[lo] = np.polynomial.polynomial.polyval((rc[lo] - rb) / (rb - r0), self.coef_low[row])
        out[hi] = np.polynomial.polynomial.polyval((rc[hi] - rb) / (1.0 - rb), self.coef_high[row])
        return np.clip(out, 0.0, 1.0)

    def evaluate(self, r) -> tuple[np.ndarray, np.ndarray]:
        """Absorbed fractions (e_abs of particle 1, of particle 2) at ``r = δ/(2R)`` (vectorised).

        0 for ``r ≤ r_min`` (the beam misses), the value at r = 1 for ``r > 1``; NaN input stays NaN.
        """
        r = np.asarray(r, dtype=float)
        shape = r.shape
        flat = r.ravel()
        e1, e2 = self._eval_one(flat, 0), self._eval_one(flat, 1)
        nan = np.isnan(flat)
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
        d = {"argument": self.argument, "r_min": float(self.r_min), "r_break": float(self.r_break),
             "coef_low": np.asarray(self.coef_low, float), "coef_high": np.asarray(self.coef_high, float),
             "rms_error": float(self.rms_error), "cv_rms_error": float(self.cv_rms_error),
             "max_abs_error": float(self.max_abs_error), "r_data": np.asarray(self.r_data, float),
             "e1_data": np.asarray(self.e1_data, float), "e2_data": np.asarray(self.e2_data, float),
             "std_error_data": np.asarray(self.std_error_data, float)}
        for k, v in self.meta.items():
            d[f"meta_{k}"] = v
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "AbsorptionFit":
        """Inverse of :meth:`to_dict` (also accepts values read back from HDF5)."""
        def scalar(v):
            v = v.item() if isinstance(v, np.ndarray) and v.ndim == 0 else v
            return v.decode() if isinstance(v, bytes) else v
        try:
            meta = {k[5:]: scalar(v) for k, v in d.items() if k.startswith("meta_")}
            return cls(r_min=float(scalar(d["r_min"])), r_break=float(scalar(d["r_break"])),
                       coef_low=np.atleast_2d(np.asarray(d["coef_low"], float)),
                       coef_high=np.atleast_2d(np.asarray(d["coef_high"], float)),
                       rms_error=float(scalar(d["rms_error"])), cv_rms_error=float(scalar(d["cv_rms_error"])),
                       max_abs_error=float(scalar(d["max_abs_error"])),
                       r_data=np.asarray(d.get("r_data", []), float), e1_data=np.asarray(d.get("e1_data", []), float),
                       e2_data=np.asarray(d.get("e2_data", []), float),
                       std_error_data=np.asarray(d.get("std_error_data", []), float), meta=meta,
                       argument=str(scalar(d.get("argument", ARGUMENT))))
        except KeyError as exc:
            raise InputError(f"absorption fit dict is missing key {exc}") from None


def fit_absorption_curve(r, e1, e2, r_min: float, std_error=None, symmetric: bool = True,
                         breakpoints=None, degrees=DEGREES, meta: dict | None = None) -> AbsorptionFit:
    """Fit the two-piece polynomial to a traced curve; choose degrees and breakpoint by LOO CV.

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
    breakpoints : array_like, optional
        Candidate breakpoints (default: r between r_min/2 and 0.3).
    degrees : iterable of int
        Candidate degrees of each piece.
    """
    r = np.asarray(r, float)
    e1, e2 = np.asarray(e1, float), np.asarray(e2, float)
    if not (r.shape == e1.shape == e2.shape) or r.ndim != 1:
        raise InputError("r, e1 and e2 must be 1-D arrays of the same length")
    keep = r > r_min + 1e-12
    rk = r[keep]
    targets = [(e1[keep] + e2[keep]) / 2.0] * 2 if symmetric else [e1[keep], e2[keep]]
    if breakpoints is None:
        breakpoints = np.unique(np.round(np.concatenate((np.linspace(0.5 * r_min, 0.0, 6),
                                                          np.linspace(0.0, 0.3, 16))), 12))
    best = None
    for rb in breakpoints:
        n_lo = int(np.sum(rk <= rb))
        n_hi = rk.size - n_lo
        for d_lo in degrees:
            if d_lo > n_lo - 1:
                break
            for d_hi in degrees:
                if d_hi > n_hi - 1:
                    break
                a = _design(rk, r_min, rb, d_lo, d_hi)
                cv = 0.0
                thetas = []
                for y in (targets[:1] if symmetric else targets):
                    loo, th = _loo_rms(a, y)
                    cv += loo**2
                    thetas.append(th)
                cv = np.sqrt(cv / len(thetas))
                if best is None or cv < best[0]:
                    best = (cv, rb, d_lo, d_hi, thetas)
    if best is None:
        raise InputError(f"too few points above r_min = {r_min} to fit e_abs(r): {rk.size}")
    cv, rb, d_lo, d_hi, thetas = best
    if symmetric:
        thetas = thetas * 2
    lows, highs = zip(*(_coefficients(th, d_lo) for th in thetas))
    fit = AbsorptionFit(r_min=float(r_min), r_break=float(rb), coef_low=np.array(lows), coef_high=np.array(highs),
                        rms_error=0.0, cv_rms_error=float(cv), max_abs_error=0.0, r_data=r, e1_data=e1, e2_data=e2,
                        std_error_data=(np.asarray(std_error, float) if std_error is not None else np.full(r.size, np.nan)),
                        meta=dict(meta or {}, symmetric=int(symmetric)))
    res1, res2 = fit.residuals()
    both = np.concatenate((res1, res2))
    fit.rms_error = float(np.sqrt(np.mean(both**2)))
    fit.max_abs_error = float(np.max(np.abs(both)))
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
