"""Centred effects of a population: which effects are derived, and how, from the free ones.

Centred effects are the residuals of the calibrated pairs about their own line: they sum to zero
and, where the population has a trend in a relative covariate ``x`` (``sum x_i = 0``), are
orthogonal to ``x`` too. These k constraints ``C^T u = 0`` (``C = [1]``, or ``[1, x]`` with a
trend) fix the last k effects given the n - k others, ``u_d = -M u_f``. The case loader reads
from here the derived effects' boxes, the prior their values and density: one home for both.
"""

from __future__ import annotations

import numpy as np

from sintercal.errors import ConfigError


def constraint_matrix(n_effects: int, covariate=None) -> np.ndarray:
    """``C[n, k]``: the columns the centred effects are orthogonal to (ones; with a trend, also
    the relative covariate ``x_i`` of each effect, in the effects' order)."""
    ones = np.ones((n_effects, 1))
    if covariate is None:
        return ones
    x = np.asarray(covariate, dtype=float)
    if x.shape != (n_effects,):
        raise ConfigError(f"needs one covariate value per effect ({n_effects})",
                          key="population.covariate", value=x.tolist())
    return np.c_[ones, x]


def derived_map(n_effects: int, covariate=None) -> np.ndarray:
    """``M[k, n - k]`` with the derived (last k) effects ``u_d = -M u_f`` of the free ones.

    Raises
    ------
    ConfigError
        With fewer than k + 1 effects (no free one to learn a spread from), or where the last two
        covariate values are equal (the two constraints then do not fix the derived effects).
    """
    c = constraint_matrix(n_effects, covariate)
    k = c.shape[1]
    if n_effects <= k:
        raise ConfigError(f"centred effects {'about a trend ' if k == 2 else ''}need at least {k + 1} "
                          "experiments", key="population.centred", value=n_effects)
    free, derived = c[: n_effects - k], c[n_effects - k:]
    if k == 2 and not abs(derived[1, 1] - derived[0, 1]) > 1e-12:
        raise ConfigError("the last two experiments have the same covariate: their effects cannot "
                          "both be derived", key="population.covariate", value=derived[:, 1].tolist())
    # C_f^T u_f + C_d^T u_d = 0  <=>  u_d = -(C_d^T)^-1 C_f^T u_f
    return np.linalg.solve(derived.T, free.T)


def derived_bounds(bound: float, n_effects: int, covariate=None) -> np.ndarray:
    """Half-widths ``[k]`` of the derived effects' boxes, ``U sum_j |M_ij|``: what they reach when
    every free effect lies in ``(-U, U)``, so that no free draw leaves them."""
    return float(bound) * np.abs(derived_map(n_effects, covariate)).sum(axis=1)


def log_volume(n_effects: int, covariate=None) -> float:
    """``log det(A^T A)^(1/2)`` of the map ``A = [I; -M]`` from the free effects to all of them:
    the density of the residual vector on its subspace, in the free effects' coordinates, carries
    this factor (``log sqrt(n)`` without a trend)."""
    m = derived_map(n_effects, covariate)
    return 0.5 * float(np.linalg.slogdet(np.eye(m.shape[0]) + m @ m.T)[1])


def residual_projection(n_effects: int, covariate=None) -> np.ndarray:
    """``I - C (C^T C)^-1 C^T`` ``[n, n]``: what n i.i.d. N(0, tau^2) draws keep as residuals about
    their own mean (or least-squares line), and their covariance in units of tau^2."""
    c = constraint_matrix(n_effects, covariate)
    return np.eye(n_effects) - c @ np.linalg.solve(c.T @ c, c.T)


def free_covariance(n_effects: int, covariate=None) -> np.ndarray:
    """Covariance ``[n - k, n - k]`` of the free effects in units of tau^2: the free block of
    :func:`residual_projection`."""
    k = constraint_matrix(n_effects, covariate).shape[1]
    return residual_projection(n_effects, covariate)[: n_effects - k, : n_effects - k]


def new_pair_scale(n_effects: int, centred: bool, x: float = 0.0, covariate=None) -> float:
    """A new pair's effect about the shared value (and trend) in units of tau.

    1 for free effects (the shared value is the population mean); ``sqrt(1 + 1/n)`` for n centred
    effects (the shared value is the pairs' mean, N(0, tau^2/n) from the population mean); with a
    trend, a new pair at relative covariate ``x`` about the pairs' own line,
    ``sqrt(1 + 1/n + x^2 / sum x_i^2)`` where ``sum x_i = 0`` (``covariate``: the calibrated pairs'
    x_i).
    """
    if not centred:
        return 1.0
    c = constraint_matrix(n_effects, covariate)
    new = np.array([1.0, float(x)])[: c.shape[1]]
    # 1 + c*^T (C^T C)^-1 c*: the new pair's own spread plus that of the fitted line at its x
    return float(np.sqrt(1.0 + new @ np.linalg.solve(c.T @ c, new)))
