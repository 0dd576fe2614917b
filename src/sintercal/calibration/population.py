"""Partial pooling: the hierarchical prior of per-experiment effects and their population spread.

Experiments of one material are different pairs: each shifts a shared parameter by its own effect
``u_i``, and the effects are drawn from one population, ``u_i ~ N(0, tau^2)``, whose spread ``tau`` is
calibrated with the shared parameters. Every ``u_i`` is a coordinate of the parameter space (the
effects are sampled, not integrated out), with this prior in place of the box's uniform one:

    p(u_i | tau) = N(u_i; 0, tau^2) / (Phi(U / tau) - Phi(-U / tau))   on (-U, U),

a normal truncated at the effect bound ``U`` and renormalised, so the prior stays a normalised
density for every ``tau`` and the evidence stays exact. ``tau`` itself keeps its box prior
(uniform on (0, tau_max)). In the space's unit coordinates (where the box prior is 1) the density
of ``u_i`` is ``2 U p(u_i | tau)``.

Why sampled rather than marginalised by Gauss-Hermite quadrature: a pair's neck curve pins its
effect far more sharply than the population spread (a width of a few per cent in log rate
against a spread of tens of per cent), and a fixed quadrature on the N(0, tau^2) scale then puts
its nodes beside the peak of the integrand (docs/calibration.md, "Pairs that differ").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from sintercal.errors import ConfigError

LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class PopulationPrior:
    """Prior of per-experiment effects given their calibrated spread.

    Attributes
    ----------
    spread : str
        Name of the spread parameter tau in the space (its box prior: uniform on (0, tau_max)).
    effects : tuple of str
        Names of the effect parameters u_i in the space (their box must be (-bound, bound)).
    bound : float
        Effect bound U: the normal prior is truncated to (-U, U) and renormalised [unit of u].
    """

    spread: str
    effects: tuple
    bound: float

    def __post_init__(self):
        object.__setattr__(self, "effects", tuple(self.effects))
        if not self.effects:
            raise ConfigError("a population needs at least one effect", key="population.effects",
                              value=[])
        if not (np.isfinite(self.bound) and self.bound > 0):
            raise ConfigError("must be a positive number", key="population.effect_bound",
                              value=self.bound)

    def to_dict(self) -> dict:
        return {"spread": self.spread, "effects": list(self.effects), "bound": float(self.bound)}

    def log_density(self, tau, effects) -> np.ndarray:
        """``log prod_i 2U p(u_i | tau)`` per row: the effects' prior in unit coordinates.

        Parameters
        ----------
        tau : array_like, shape (N,)
            Spreads (> 0) [unit of u].
        effects : array_like, shape (N, m)
            The effects u_i of each row, inside (-U, U).
        """
        tau = np.asarray(tau, dtype=float)
        u = np.atleast_2d(np.asarray(effects, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            # log(Phi(U/tau) - Phi(-U/tau)) = log(1 - 2 Phi(-U/tau)), no cancellation for small tau
            log_mass = np.log1p(-2.0 * ndtr(-self.bound / tau))
            z = u / tau[:, None]
            per = -0.5 * z * z - np.log(tau)[:, None] - 0.5 * LOG_2PI - log_mass[:, None]
        out = np.sum(per, axis=1) + u.shape[1] * np.log(2.0 * self.bound)
        return np.where(np.isfinite(out) & (tau > 0), out, -np.inf)

    def draw_new(self, tau, rng) -> np.ndarray:
        """One new effect per spread ``tau[N]``: the effect of a pair not calibrated, from the
        same truncated population (rejection; the truncation at U >> tau rarely rejects)."""
        tau = np.asarray(tau, dtype=float)
        out = rng.standard_normal(tau.shape) * tau
        bad = np.abs(out) >= self.bound
        while bad.any():
            out[bad] = rng.standard_normal(int(bad.sum())) * tau[bad]
            bad = np.abs(out) >= self.bound
        return out
