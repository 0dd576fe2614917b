"""Importance weights in log space and the effective sample size."""

from __future__ import annotations

import numpy as np


def logsumexp(a, axis=-1, keepdims=False):
    """``log(sum(exp(a)))`` along ``axis``, stable, -inf where every entry is -inf.

    A plain-numpy version: scipy's array-API wrapper costs ~0.5 ms per call, which dominated the
    filter's per-iteration overhead.
    """
    a = np.asarray(a, dtype=float)
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True)) + m
    return out if keepdims else np.squeeze(out, axis=axis)


def normalize_log_weights(log_w) -> np.ndarray:
    """``exp(log_w - logsumexp(log_w))``; -inf entries (failed samples) get exactly 0.

    Never underflows to NaN, whatever the scale of ``log_w`` (GrainLearning multiplies per-step
    linear likelihoods and returns NaN at small sigma).
    """
    log_w = np.asarray(log_w, dtype=float)
    if not np.any(np.isfinite(log_w)):
        raise ValueError("no finite log-weight")
    return np.exp(log_w - logsumexp(log_w, axis=-1, keepdims=True))


def effective_sample_size(w) -> float:
    """Normalised ESS ``1 / (N sum w_i^2)`` in (0, 1] of weights ``w`` that sum to 1."""
    w = np.asarray(w, dtype=float)
    return float(1.0 / (w.size * np.sum(w * w)))


def sequential_weights(log_lik_steps, log_proposal=None) -> np.ndarray:
    """Posterior weights after each time step (GrainLearning's recursion, in log space).

    ``w_t ∝ prod_{s<=t} L_s / q``: identical to GrainLearning's per-step normalised products.

    Parameters
    ----------
    log_lik_steps : array_like, shape (N, T)
    log_proposal : array_like, shape (N,), optional
        Log proposal density (any additive constant); default uniform.

    Returns
    -------
    numpy.ndarray, shape (T, N)
    """
    ll = np.asarray(log_lik_steps, dtype=float)
    lq = np.zeros(ll.shape[0]) if log_proposal is None else np.asarray(log_proposal, float)
    return normalize_log_weights(np.cumsum(ll, axis=1).T - lq[None])
