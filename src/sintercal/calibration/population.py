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

**Centred effects** (``derived`` set: the name of the last effect). The likelihood of pair i depends
on the shared value and ``u_i`` only through their sum, so the sampled space has a ridge: the
shared parameter up and every effect down by the same amount. Its length is the population
spread over sqrt(n), and a Gaussian-mixture proposal follows it thinly where tau is large. With
centred effects the shared parameter is the calibrated pairs' mean (of log values on the log
scale) and the effects are deviations from it that sum to zero: the last effect is derived,
``u_n = -sum_{i<n} u_i``, and the population mean is integrated out analytically under a flat
prior, which removes the ridge. The free effects then have the prior of n i.i.d. N(0, tau^2)
draws less their mean,

    p(u_1..u_{n-1} | tau) = sqrt(n) (2 pi tau^2)^(-(n-1)/2) exp(-sum_{i<=n} u_i^2 / (2 tau^2)),

truncated to the box and not renormalised: each free effect's box is (-U, U), the derived one's
(-(n-1) U, (n-1) U) so that no free draw leaves it, and the mass outside is below
2 (n - 1) Phi(-U/tau) (below 4e-4 for n <= 5 and U >= 4 tau). Given the pairs, the population
mean lies N(0, tau^2/n) from their mean, so a new pair's effect from the shared value spreads
as N(0, tau^2 (1 + 1/n)).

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


def new_pair_scale(n_effects: int, centred: bool) -> float:
    """A new pair's effect from the shared value in units of tau: 1 for free effects (the shared
    value is the population mean), sqrt(1 + 1/n) for n centred effects (the shared value is the
    pairs' mean, which lies N(0, tau^2/n) from the population mean)."""
    return float(np.sqrt(1.0 + 1.0 / n_effects)) if centred else 1.0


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
    derived : str, optional
        Centred effects: the name of the last effect, ``-sum`` of the others (its box must be
        ``(-(n-1) U, (n-1) U)``); the shared parameter is then the pairs' mean. Default: none,
        every effect is free and the shared parameter is the population mean.
    """

    spread: str
    effects: tuple
    bound: float
    derived: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "effects", tuple(self.effects))
        if not self.effects:
            raise ConfigError("a population needs at least one effect", key="population.effects",
                              value=[])
        if not (np.isfinite(self.bound) and self.bound > 0):
            raise ConfigError("must be a positive number", key="population.effect_bound",
                              value=self.bound)
        if self.derived is not None and (self.derived != self.effects[-1] or len(self.effects) < 2):
            raise ConfigError("the derived effect must be the last of two or more effects",
                              key="population.derived", value=self.derived)

    @property
    def centred(self) -> bool:
        """Whether the effects sum to zero (the shared parameter is the pairs' mean)."""
        return self.derived is not None

    @property
    def derived_bound(self) -> float:
        """Half-width of the derived effect's box, ``(n - 1) U``: no free draw leaves it."""
        return (len(self.effects) - 1) * float(self.bound)

    def new_effect_scale(self) -> float:
        """A new pair's effect from the shared value in units of tau (:func:`new_pair_scale`)."""
        return new_pair_scale(len(self.effects), self.centred)

    def to_dict(self) -> dict:
        d = {"spread": self.spread, "effects": list(self.effects), "bound": float(self.bound)}
        return {**d, "derived": self.derived} if self.centred else d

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
        if self.centred:
            return self._centred_log_density(tau, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            # log(Phi(U/tau) - Phi(-U/tau)) = log(1 - 2 Phi(-U/tau)), no cancellation for small tau
            log_mass = np.log1p(-2.0 * ndtr(-self.bound / tau))
            z = u / tau[:, None]
            per = -0.5 * z * z - np.log(tau)[:, None] - 0.5 * LOG_2PI - log_mass[:, None]
        out = np.sum(per, axis=1) + u.shape[1] * np.log(2.0 * self.bound)
        return np.where(np.isfinite(out) & (tau > 0), out, -np.inf)

    def _centred_log_density(self, tau, u) -> np.ndarray:
        """Centred effects: the density of the n - 1 free ones in their unit coordinates; rows
        whose effects do not sum to zero (the derived one is not minus the others) get -inf."""
        n = u.shape[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            out = (-0.5 * (n - 1) * (LOG_2PI + 2.0 * np.log(tau)) + 0.5 * np.log(n)
                   - np.sum(u * u, axis=1) / (2.0 * tau * tau) + (n - 1) * np.log(2.0 * self.bound))
        centred = np.abs(np.sum(u, axis=1)) <= 1e-9 * self.bound * n
        return np.where(np.isfinite(out) & (tau > 0) & centred, out, -np.inf)

    def draw_new(self, tau, rng) -> np.ndarray:
        """One new effect per spread ``tau[N]``: the effect of a pair not calibrated, from the
        same truncated population (rejection; the truncation at U >> tau rarely rejects), about
        the shared value: N(0, tau^2), or N(0, tau^2 (1 + 1/n)) for centred effects."""
        tau = np.asarray(tau, dtype=float) * self.new_effect_scale()
        out = rng.standard_normal(tau.shape) * tau
        bad = np.abs(out) >= self.bound
        while bad.any():
            out[bad] = rng.standard_normal(int(bad.sum())) * tau[bad]
            bad = np.abs(out) >= self.bound
        return out
