"""Choose the noise multiplier sigma so that the effective sample size hits its target.

Weights at sigma are ``w_i ∝ exp(b_i - chi2_i / (2 sigma))`` with ``b_i = log prior - log q``
(the sigma-dependent normalisation of the Gaussian is common to all samples and cancels).
Without a proposal correction (``b`` constant) the ESS rises monotonically from ~1/N (sigma -> 0)
to 1 (sigma -> inf). With the correction it rises to a maximum near the sigma the proposal was
fitted for and may fall again towards ``ESS(b)``. We want the sharpening root: scan a data-driven
log-sigma grid from small sigma upwards, take the first bracket that crosses the target and refine
it with Brent's method on log sigma. Nothing here depends on the previous sigma, so sigma may rise
between iterations (GrainLearning's bracket can only shrink).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from sintercal.errors import ConfigError

from .weights import logsumexp, effective_sample_size, normalize_log_weights


@dataclass
class SigmaSolution:
    """Result of :func:`solve_sigma`.

    Attributes
    ----------
    sigma : float
        Chosen variance multiplier (dimensionless; sqrt(sigma) is the relative noise).
    ess : float
        ESS achieved at ``sigma``.
    reachable : bool
        False when no sigma reaches the target; then ``sigma`` maximises the ESS.
    """

    sigma: float
    ess: float
    reachable: bool


def log_ess(log_sigma, dchi2, base, n_ref=None) -> np.ndarray:
    """log of ``ESS / n_ref`` for an array of ``log_sigma`` (vectorised over the grid)."""
    ls = np.atleast_1d(np.asarray(log_sigma, dtype=float))
    a = base[None, :] - 0.5 * dchi2[None, :] * np.exp(-ls)[:, None]
    n_ref = dchi2.size if n_ref is None else n_ref
    return 2 * logsumexp(a, axis=1) - logsumexp(2 * a, axis=1) - np.log(n_ref)


def check_ess_target(ess_target):
    """Raise :class:`ConfigError` unless ``0 < ess_target < 1``."""
    if not (isinstance(ess_target, (int, float)) and 0 < ess_target < 1):
        raise ConfigError("ess_target must lie in the open interval (0, 1)", key="ess_target",
                          value=ess_target)


def solve_sigma(chi2, log_base=None, ess_target=0.3, n_ref=None,
                points_per_decade=8) -> SigmaSolution:
    """Solve ``ESS(sigma) = ess_target`` on log sigma.

    Parameters
    ----------
    chi2 : array_like, shape (N,)
        Sigma-free misfits; NaN/inf rows (failed samples) get weight 0 but count in N.
    log_base : array_like, shape (N,), optional
        ``log prior - log q`` per sample (default 0: no proposal correction).
    ess_target : float
        Target normalised ESS in (0, 1).
    n_ref : int, optional
        Normalisation of the ESS, ``ESS = 1 / (n_ref sum w^2)``; default N. The filter pools all
        iterations' samples and normalises by the samples per iteration.
    points_per_decade : int
        Resolution of the bracketing scan.

    Returns
    -------
    SigmaSolution
        With Brent's method the achieved ESS equals the target to ~1e-9 whenever reachable.
    """
    check_ess_target(ess_target)
    chi2 = np.asarray(chi2, dtype=float)
    base = np.zeros(chi2.size) if log_base is None else np.asarray(log_base, dtype=float)
    ok = np.isfinite(chi2) & np.isfinite(base)
    if not ok.any():
        raise ValueError("no sample with a finite misfit")
    dchi2 = np.where(ok, chi2 - np.min(chi2[ok]), 0.0)
    base = np.where(ok, base, -np.inf)
    target = np.log(ess_target)
    gaps = dchi2[ok][dchi2[ok] > 0]
    if gaps.size == 0:  # all finite samples fit equally well: the ESS does not depend on sigma
        w = normalize_log_weights(base)
        ess = effective_sample_size(w) * w.size / (w.size if n_ref is None else n_ref)
        warnings.warn("all samples have the same misfit; sigma is undetermined, using 1",
                      stacklevel=2)
        return SigmaSolution(1.0, ess, ess >= ess_target)
    # Between these ends every exponent -dchi2/(2 sigma) goes from <= -50 (only the best sample
    # survives) to >= -5e-4 (all equal), so the grid spans the whole ESS range.
    lo, hi = np.log(gaps.min() / 100.0), np.log(gaps.max() * 1e3)
    n = max(int(np.ceil((hi - lo) / np.log(10) * points_per_decade)), 2) + 1
    grid = np.linspace(lo, hi, n)
    le = log_ess(grid, dchi2, base, n_ref)
    above = np.flatnonzero(le >= target)
    if above.size == 0:
        k = int(np.argmax(le))
        warnings.warn(f"ESS target {ess_target} unreachable (max ESS {np.exp(le[k]):.4f}); "
                      "using the sigma of maximum ESS", stacklevel=2)
        return SigmaSolution(float(np.exp(grid[k])), float(np.exp(le[k])), False)
    k = int(above[0])
    if k == 0:  # already at/above target where only the best sample survives (ties)
        return SigmaSolution(float(np.exp(grid[0])), float(np.exp(le[0])), True)
    # scipy.optimize here, not at import: the workflow reads the settings of every case when it
    # parses (each job, each dry run), and the import alone costs half a second
    from scipy.optimize import brentq

    f = lambda x: float(log_ess(x, dchi2, base, n_ref)[0]) - target  # noqa: E731
    root = brentq(f, grid[k - 1], grid[k], xtol=1e-12, rtol=1e-12)
    ess = float(np.exp(log_ess(root, dchi2, base, n_ref)[0]))
    return SigmaSolution(float(np.exp(root)), ess, True)
