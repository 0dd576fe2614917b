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

**Centred about a trend** (``derived_trend`` and ``covariate`` set too). Where the shift of pair i
is ``u_i + b x_i`` with a calibrated slope b, a linear pattern in the effects trades against b: a
second ridge that the sum constraint leaves. The effects are then the residuals about the pairs'
own least-squares line, orthogonal to ``x`` as well (the last two derived,
:mod:`sintercal.centring`), the population's line integrated out under a flat prior, and the free
effects' density is ``(2 pi tau^2)^(-(n-2)/2) det(A^T A)^(1/2) exp(-sum u_i^2 / (2 tau^2))`` with
``A`` the map from the n - 2 free effects to all n. A new pair at x spreads by
``tau sqrt(1 + 1/n + x^2 / sum x_i^2)`` about the line.

Why sampled rather than marginalised by Gauss-Hermite quadrature: a pair's neck curve pins its
effect far more sharply than the population spread (a width of a few per cent in log rate
against a spread of tens of per cent), and a fixed quadrature on the N(0, tau^2) scale then puts
its nodes beside the peak of the integrand (docs/calibration.md, "Pairs that differ").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from sintercal.centring import constraint_matrix, derived_bounds, derived_map, log_volume, new_pair_scale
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
    derived : str, optional
        Centred effects: the name of the last effect, derived from the others so that they sum to
        zero (its box: :attr:`derived_bounds`); the shared parameter is then the pairs' mean.
        Default: none, every effect is free and the shared parameter is the population mean.
    derived_trend : str, optional
        Centred effects about a trend: the name of the second-last effect, derived with the last
        one so that the effects also are orthogonal to ``covariate``; the shared parameter and the
        trend's slope are then the pairs' own least-squares line.
    covariate : tuple of float, optional
        With ``derived_trend``: each effect's relative covariate x_i (summing to zero).
    """

    spread: str
    effects: tuple
    bound: float
    derived: str | None = None
    derived_trend: str | None = None
    covariate: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "effects", tuple(self.effects))
        if self.covariate is not None:
            object.__setattr__(self, "covariate", tuple(float(x) for x in self.covariate))
        if not self.effects:
            raise ConfigError("a population needs at least one effect", key="population.effects",
                              value=[])
        if not (np.isfinite(self.bound) and self.bound > 0):
            raise ConfigError("must be a positive number", key="population.effect_bound",
                              value=self.bound)
        if self.derived is not None and (self.derived != self.effects[-1] or len(self.effects) < 2):
            raise ConfigError("the derived effect must be the last of two or more effects",
                              key="population.derived", value=self.derived)
        trend_misplaced = self.derived_trend is not None and (
            self.derived is None or self.effects[-2:-1] != (self.derived_trend,))
        if (self.derived_trend is None) != (self.covariate is None) or trend_misplaced:
            raise ConfigError("centred effects about a trend derive the second-last effect, after the "
                              "last, and need each effect's covariate", key="population.derived_trend",
                              value=self.derived_trend)
        if self.derived is not None:
            derived_map(len(self.effects), self.covariate)  # enough effects, distinct covariates

    @property
    def centred(self) -> bool:
        """Whether the effects sum to zero (the shared parameter is the pairs' mean)."""
        return self.derived is not None

    @property
    def derived_names(self) -> tuple:
        """The derived effects in the effects' order (none, the last, or the last two)."""
        return tuple(n for n in (self.derived_trend, self.derived) if n is not None)

    @property
    def derived_bounds(self) -> dict:
        """``{derived effect: half-width of its box}``: what it reaches when every free effect
        lies in (-U, U) (``(n - 1) U`` without a trend), so that no free draw leaves it."""
        reach = derived_bounds(self.bound, len(self.effects), self.covariate) if self.centred else ()
        return dict(zip(self.derived_names, (float(r) for r in reach)))

    def new_effect_scale(self, x: float = 0.0) -> float:
        """A new pair's effect from the shared value (and trend) in units of tau, at relative
        covariate ``x`` (:func:`sintercal.centring.new_pair_scale`)."""
        return new_pair_scale(len(self.effects), self.centred, x, self.covariate)

    def to_dict(self) -> dict:
        d = {"spread": self.spread, "effects": list(self.effects), "bound": float(self.bound)}
        if self.derived_trend is not None:
            d.update(derived_trend=self.derived_trend, covariate=list(self.covariate))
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
        """Centred effects: the density of the n - k free ones in their unit coordinates (k = 1, or
        2 about a trend), ``(2 pi tau^2)^(-(n-k)/2) det(A^T A)^(1/2) exp(-|u|^2 / (2 tau^2))`` with
        ``A`` the map from the free effects to all of them; rows whose derived effects do not meet
        the constraints get -inf."""
        n = u.shape[1]
        c = constraint_matrix(n, self.covariate)
        k = c.shape[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            out = (-0.5 * (n - k) * (LOG_2PI + 2.0 * np.log(tau)) + log_volume(n, self.covariate)
                   - np.sum(u * u, axis=1) / (2.0 * tau * tau) + (n - k) * np.log(2.0 * self.bound))
        scale = np.abs(c).sum(axis=0) * self.bound
        centred = np.all(np.abs(u @ c) <= 1e-9 * scale, axis=1)
        return np.where(np.isfinite(out) & (tau > 0) & centred, out, -np.inf)

    def draw_new(self, tau, rng, x: float = 0.0) -> np.ndarray:
        """One new effect per spread ``tau[N]``: the effect of a pair not calibrated, at relative
        covariate ``x``, from the same truncated population (rejection; the truncation at U >> tau
        rarely rejects), about the shared value: N(0, tau^2), or for centred effects
        N(0, tau^2 s^2) with ``s`` of :meth:`new_effect_scale`."""
        tau = np.asarray(tau, dtype=float) * self.new_effect_scale(x)
        out = rng.standard_normal(tau.shape) * tau
        bad = np.abs(out) >= self.bound
        while bad.any():
            out[bad] = rng.standard_normal(int(bad.sum())) * tau[bad]
            bad = np.abs(out) >= self.bound
        return out
