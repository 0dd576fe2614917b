"""Tempering exponent from the ESS target, and the evidence of the pooled samples.

The filter targets ``pi_beta ∝ prior * L^beta`` and raises beta towards 1 (the posterior). With the
pooled deterministic-mixture base weights ``b_i = log prior(u_i) - log q_mix(u_i)`` (unit
coordinates, where the prior density is 1 on the box) and the untempered log-likelihoods
``l_i``, the weights at beta are ``w_i ∝ exp(b_i + beta l_i)``. The next beta is the largest one in
``[beta_prev, 1]`` whose ESS still reaches the target; beta = 1 once the ESS at 1 does.

Evidence: the mean of the unnormalised weights at beta = 1 estimates ``Z = ∫ prior L``,

    log Z = logsumexp(b_i + l_i) - log N_tot,

with relative Monte-Carlo error ``sqrt(sum w_i^2 - 1/N_tot)`` (w normalised; the delta method for
the mean of the importance weights), which is also the standard error of ``log Z``.

That error assumes independent draws from a fixed proposal. The proposals are fitted to the same
samples, and a proposal that misses part of the posterior leaves weights whose spread
understates the error (a hierarchical twin saw z-scores with a standard deviation near 2). Each
iteration k at beta = 1 gives an estimate of its own, ``log Z_k = logsumexp(log prior - log q_k +
l) - log N_k`` over its samples and its own proposal q_k, unbiased given q_k; their spread over
the K >= 2 iterations at beta = 1 is the error one sees between proposals, ``sd(log Z_k) / sqrt(K)``
(:func:`batch_error`). The stated error is the larger of the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .weights import logsumexp


def normalized_ess(log_w, n_ref) -> float:
    """``(sum w)^2 / sum w^2 / n_ref`` for unnormalised log weights (-inf: weight 0)."""
    log_w = np.asarray(log_w, dtype=float)
    if not np.any(np.isfinite(log_w)):
        return 0.0
    return float(np.exp(2 * logsumexp(log_w) - logsumexp(2 * log_w)) / n_ref)


@dataclass
class BetaSolution:
    """Result of :func:`solve_beta`: the exponent and the normalised ESS it gives."""

    beta: float
    ess: float


def solve_beta(log_likelihood, log_base, beta_prev=0.0, ess_target=0.3, n_ref=None,
               grid=64) -> BetaSolution:
    """Largest ``beta`` in ``[beta_prev, 1]`` with ``ESS(beta) >= ess_target``.

    Parameters
    ----------
    log_likelihood : array_like, shape (M,)
        Untempered log-likelihoods (``-inf`` for failed samples).
    log_base : array_like, shape (M,)
        ``log prior - log q_mix`` of the pooled samples.
    beta_prev : float
        The previous iteration's exponent; beta never decreases.
    ess_target : float
        Target of ``ESS / n_ref``.
    n_ref : int, optional
        Normalisation of the ESS (the samples per iteration); default M.
    grid : int
        Points of the bracketing scan on ``[beta_prev, 1]`` before Brent's refinement (the ESS need
        not be monotone in beta with a proposal correction; the first crossing is taken).

    Returns
    -------
    BetaSolution
        ``beta = 1`` when the ESS at 1 reaches the target; ``beta = beta_prev`` when even that
        exponent falls short (the next proposal, fitted there, raises the ESS).
    """
    ll = np.asarray(log_likelihood, dtype=float)
    base = np.asarray(log_base, dtype=float)
    n_ref = ll.size if n_ref is None else int(n_ref)
    ok = np.isfinite(ll) & np.isfinite(base)
    ll, base = np.where(ok, ll, 0.0), np.where(ok, base, -np.inf)
    ll = ll - np.max(ll[ok]) if ok.any() else ll

    def gap(beta):
        return np.log(max(normalized_ess(base + beta * ll, n_ref), 1e-300)) - np.log(ess_target)

    beta_prev = float(beta_prev)
    if gap(1.0) >= 0:
        return BetaSolution(1.0, normalized_ess(base + ll, n_ref))
    if gap(beta_prev) <= 0:
        return BetaSolution(beta_prev, normalized_ess(base + beta_prev * ll, n_ref))
    betas = beta_prev + (1.0 - beta_prev) * np.linspace(0.0, 1.0, grid + 1) ** 2
    gaps = np.array([gap(b) for b in betas])
    k = int(np.flatnonzero(gaps < 0)[0])
    beta = brentq(gap, betas[k - 1], betas[k], xtol=1e-12, rtol=1e-10)
    return BetaSolution(float(beta), normalized_ess(base + beta * ll, n_ref))


@dataclass
class Evidence:
    """Log marginal likelihood ``log Z`` and its Monte-Carlo standard error."""

    log_evidence: float
    mc_error: float
    n_samples: int


def log_evidence(log_likelihood, log_base) -> Evidence:
    """Importance-sampling estimate of ``log Z`` from pooled samples (see the module docstring)."""
    log_w = np.asarray(log_base, dtype=float) + np.asarray(log_likelihood, dtype=float)
    log_w = np.where(np.isfinite(log_w), log_w, -np.inf)
    m = log_w.size
    total = logsumexp(log_w)
    w = np.exp(log_w - total)
    rel = float(np.sqrt(max(np.sum(w * w) - 1.0 / m, 0.0)))
    return Evidence(float(total - np.log(m)), rel, int(m))


def iteration_log_evidence(log_prior, log_proposal, log_likelihood) -> float:
    """``log Z_k`` of one iteration's samples under its own proposal (unit coordinates)."""
    log_w = (np.asarray(log_prior, dtype=float) - np.asarray(log_proposal, dtype=float)
             + np.asarray(log_likelihood, dtype=float))
    log_w = np.where(np.isfinite(log_w), log_w, -np.inf)
    return float(logsumexp(log_w) - np.log(log_w.size))


def batch_error(log_z_iterations) -> float:
    """Standard error of the pooled ``log Z`` from the spread of the per-iteration estimates
    ``log Z_k`` (:func:`iteration_log_evidence`) of the iterations at beta = 1: ``sd / sqrt(K)``;
    NaN for fewer than two (or non-finite) estimates."""
    z = np.asarray(log_z_iterations, dtype=float)
    z = z[np.isfinite(z)]
    if z.size < 2:
        return float("nan")
    return float(np.std(z, ddof=1) / np.sqrt(z.size))
