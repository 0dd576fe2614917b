"""Pointwise log-likelihood: one term per measured point whose sum is the series' log-likelihood.

For a per-point model check (PSIS-LOO, WAIC) a series' log-likelihood
(:meth:`sintercal.calibration.noise.NoiseModel.log_likelihood`) is split by the chain rule,
``log p(r) = sum_i log p(r_i | r_1 .. r_{i-1})``, so the terms add up exactly to what the filter
weighted:

* AR(1) correlation: the term of point i is that of its innovation
  ``e_i = (r_i - phi_i r_{i-1}) / sqrt(1 - phi_i^2)`` with its share ``-1/2 log(1 - phi_i^2)`` of
  the log-determinant (point 1 and the first point after a correlation break: ``e_i = r_i``);
* Matern-3/2 correlation: ``e = L^-1 r`` with L the Cholesky factor of the correlation matrix,
  e_i the residual given the earlier ones over its conditional sd ``L_ii``, with the share
  ``-log L_ii``;
* fixed sigma: ``log N(e_i; 0, sigma^2)``;
* sigma marginalised under InvGamma(a, b): a Student-t of the innovation given the earlier ones
  of its series (or of its noise group, whose members share sigma, in order),
  ``t_{2 a_i}(e_i; 0, b_i / a_i)`` with ``a_i = a + (i-1)/2`` and ``b_i = b + S_{<i}/2``.

* a grid of correlation times (the likelihood a uniform average over the grid's AR(1) models
  k): the term of point i is ``log sum_k w_k,i p_k(r_i | r_<i)``, each model's conditional
  weighted by its posterior given the earlier points, ``w_k,i`` proportional to
  ``p_k(r_1 .. r_{i-1})``; the terms then add up to the log of the average.

The terms are conditionals given earlier points, not the leave-one-out conditionals
``log p(r_i | r_{-i})`` of a non-factorising model: with correlated residuals or a marginalised
sigma, LOO on them approximates leaving one point out (exact for fixed sigma, no correlation).
A ``one_curve`` group's copies add nothing to the likelihood and get no terms.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.special import gammaln, logsumexp

from .likelihood import interpolate_curves, is_copy, noise_key
from .noise import ar1_steps, decorrelate, matern32_factor, whiten


def _steps(noise, times) -> tuple[np.ndarray, np.ndarray]:
    """``(phi_i, 1 - phi_i^2)`` of the steps between ``times`` [s] under ``noise``'s AR(1)."""
    return ar1_steps(times, noise.correlation_time_s, noise.correlation_breaks_s)


def innovations(noise, residuals, times) -> tuple[np.ndarray, np.ndarray]:
    """``(e[N, n], log_det[n])``: the decorrelated residuals of ``residuals[N, n]`` at ``times[n]``
    [s] under ``noise``'s correlation, and each point's share of the log-determinant term (its
    sum is ``NoiseModel.sum_of_squares``'s ``log_det``; zeros without correlation)."""
    r = np.atleast_2d(np.asarray(residuals, dtype=float))
    if noise.correlation == "none":
        return r, np.zeros(r.shape[1])
    if noise.correlation == "matern32":
        factor = matern32_factor(times, noise.correlation_time_s, noise.correlation_breaks_s)
        return whiten(r, factor), -np.log(np.diag(factor))
    phi, one_minus = _steps(noise, times)
    return decorrelate(r, phi, one_minus), np.r_[0.0, -0.5 * np.log(one_minus)]


def measurement_noise(noise, sigma, times, rng) -> np.ndarray:
    """Draws ``[N, n]`` of measurement noise at ``times[n]`` [s], row k with standard deviation
    ``sigma[k]`` [unit of the series] and ``noise``'s correlation (the inverse of
    :func:`innovations`)."""
    sigma = np.asarray(sigma, dtype=float)
    out = sigma[:, None] * rng.standard_normal((sigma.size, np.asarray(times).size))
    if noise.correlation == "matern32":
        return out @ matern32_factor(times, noise.correlation_time_s, noise.correlation_breaks_s).T
    if noise.correlation == "ar1":
        phi, one_minus = _steps(noise, times)
        for i in range(1, out.shape[1]):
            out[:, i] = phi[i - 1] * out[:, i - 1] + np.sqrt(one_minus[i - 1]) * out[:, i]
    return out


def chained_terms(noise, e, log_det) -> np.ndarray:
    """Per-point terms ``[N, n]`` of innovations ``e[N, n]`` that share one sigma, in order
    (see the module docstring); ``log_det[n]`` is added point by point."""
    e = np.atleast_2d(np.asarray(e, dtype=float))
    e2 = e * e
    if noise.kind == "fixed":
        sigma = float(noise.sigma)
        terms = -0.5 * e2 / sigma ** 2 - np.log(sigma) - 0.5 * np.log(2 * np.pi)
    else:
        a = float(noise.shape) + 0.5 * np.arange(e.shape[1])
        b = float(noise.shape) * float(noise.scale) ** 2 + 0.5 * (np.cumsum(e2, axis=1) - e2)
        terms = (gammaln(a + 0.5) - gammaln(a) + a * np.log(b) - (a + 0.5) * np.log(b + 0.5 * e2)
                 - 0.5 * np.log(2 * np.pi))
    return terms + np.asarray(log_det, dtype=float)


def pointwise_log_likelihood(noise, residuals, times) -> np.ndarray:
    """Pointwise log-likelihood ``[N, n]`` of one series' residuals ``r[N, n]`` (model minus data,
    in the series' unit) at ``times[n]`` [s]; row sums equal ``noise.log_likelihood``."""
    return chained_terms(noise, *innovations(noise, residuals, times))


def observations_pointwise(observations, simulations) -> dict:
    """``{series: terms[N, T]}`` of simulated ``{series: (times[T_sim], curves[N, 1, T_sim])}``
    against ``observations`` (the ``bayesian`` likelihood; curves interpolated onto the measured
    times as there). Members of a noise group are chained in order, so the terms of all series add
    up to :func:`sintercal.calibration.likelihood.compute_log_likelihood`; a ``one_curve`` group's
    copies are left out."""
    chains = {}  # noise key -> (noise, [(name, e, log_det)])
    for exp in observations:
        if is_copy(exp, chains):
            continue
        times, curves = simulations[exp.name]
        x = interpolate_curves(np.asarray(times, float), np.asarray(curves, float), exp.times)
        chains.setdefault(noise_key(exp), (exp.noise, []))[1].append(
            (exp, x[:, 0, :] - exp.values[0][None]))
    out = {}
    for noise, members in chains.values():
        if noise.correlation_grid:
            terms = _grid_terms(noise, [(exp.times, r) for exp, r in members])
        else:
            terms = chained_terms(noise, *(np.concatenate(part, axis=-1) for part in zip(
                *(innovations(exp.noise, r, exp.times) for exp, r in members))))
        ends = np.cumsum([r.shape[1] for _, r in members])[:-1]
        out.update({exp.name: t for (exp, _), t in zip(members, np.split(terms, ends, axis=1))})
    return {exp.name: out[exp.name] for exp in observations if exp.name in out}


def grid_member(noise, tau):
    """The single-time model of a grid of correlation times at ``tau`` [s] (0: independent)."""
    if tau == 0.0:
        return replace(noise, correlation="none", correlation_time_s=None, correlation_breaks_s=())
    return replace(noise, correlation_time_s=float(tau))


def _grid_terms(noise, members) -> np.ndarray:
    """Chain-rule terms ``[N, n]`` of residuals that share one sigma and one grid of correlation
    times (``members``: ``(times, residuals[N, n_j])`` in order): each point's conditional is the
    mixture of the grid models' conditionals, weighted by their posterior given the earlier
    points (a uniform prior over the grid)."""
    per_model = []
    for tau in noise.correlation_grid:
        model = grid_member(noise, tau)
        e, log_det = (np.concatenate(part, axis=-1) for part in zip(
            *(innovations(model, r, times) for times, r in members)))
        per_model.append(chained_terms(model, e, log_det))
    t = np.stack(per_model)                                   # [K, N, n]
    before = np.cumsum(t, axis=2) - t                         # log p_k(r_<i)
    log_prior = -np.log(t.shape[0])
    return logsumexp(log_prior + before + t, axis=0) - logsumexp(log_prior + before, axis=0)
