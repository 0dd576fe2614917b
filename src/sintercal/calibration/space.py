"""Parameter space: names, units, bounds, scales and the coordinate transforms.

Three coordinate systems are used throughout the package:

* **physical** ``theta`` -- the model's parameters in SI units;
* **unit** ``u`` in the open cube (0, 1)^p -- affine in ``theta`` (linear scale) or in
  ``log(theta)`` (log scale). The prior is uniform in these coordinates, i.e. uniform for
  linear parameters and log-uniform for log-scale parameters;
* **normalised** ``z = logit(u)`` in R^p -- unbounded; the Gaussian-mixture proposal lives here, so
  every draw maps strictly inside the bounds and the proposal needs no truncation correction.

A population with centred effects has derived parameters (its last effect, minus the sum of the
others; about a trend its last two, :mod:`sintercal.centring`): ``theta`` and ``u`` always carry
them, but the normalised coordinates, the proposal and the densities are those of the free
parameters only (``space.free``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.special import expit, logit, ndtr, ndtri
from scipy.stats import qmc

from sintercal.centring import derived_map, free_covariance
from sintercal.errors import ConfigError, InputError

_SCALES = ("linear", "log")


@dataclass(frozen=True)
class Parameter:
    """One calibrated parameter.

    Parameters
    ----------
    name : str
        Identifier (used as HDF5/CSV column name).
    lower, upper : float
        Open bounds in physical units; ``lower < upper`` (and ``lower > 0`` for ``scale="log"``).
    unit : str
        Physical unit, e.g. ``"N/m"``; informative only.
    scale : {"linear", "log"}
        Sample and fit in ``theta`` or in ``log(theta)``; use ``"log"`` for positive parameters
        that span decades.
    """

    name: str
    lower: float
    upper: float
    unit: str = ""
    scale: str = "linear"

    def __post_init__(self):
        key = f"parameters.{self.name}"
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("parameter name must be a non-empty string", key="parameters.name",
                              value=self.name)
        lo, hi = float(self.lower), float(self.upper)
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ConfigError("bounds must be finite", key=key, value=(self.lower, self.upper))
        if not lo < hi:
            raise ConfigError("lower bound must be < upper bound", key=key,
                              value=(self.lower, self.upper))
        if self.scale not in _SCALES:
            raise ConfigError(f"scale must be one of {_SCALES}", key=key + ".scale",
                              value=self.scale)
        if self.scale == "log" and lo <= 0:
            raise ConfigError("log-scale parameter needs lower bound > 0", key=key + ".lower",
                              value=self.lower)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)


class ParameterSpace:
    """An ordered set of :class:`Parameter` with vectorised coordinate transforms.

    Parameters
    ----------
    parameters : sequence of Parameter or dict
        Dicts are passed to ``Parameter(**d)``.
    population : PopulationPrior or dict, optional
        Per-experiment effects whose prior is a normal of calibrated spread
        (:class:`~sintercal.calibration.population.PopulationPrior`) instead of their box's uniform
        one; every other parameter keeps the uniform prior of its box.
    """

    def __init__(self, parameters, population=None):
        params = [p if isinstance(p, Parameter) else Parameter(**p) for p in parameters]
        if not params:
            raise ConfigError("parameter space needs at least one parameter", key="parameters",
                              value=[])
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise ConfigError("parameter names must be unique", key="parameters", value=names)
        self.parameters = tuple(params)
        self.names = tuple(names)
        self.units = tuple(p.unit for p in params)
        self.scales = tuple(p.scale for p in params)
        self.lower = np.array([p.lower for p in params])
        self.upper = np.array([p.upper for p in params])
        self._log = np.array([s == "log" for s in self.scales])
        # Bounds in the "scaled" coordinate (theta or log theta) for the affine map to u.
        self._a = np.where(self._log, np.log(np.where(self._log, self.lower, 1.0)), self.lower)
        self._b = np.where(self._log, np.log(np.where(self._log, self.upper, 1.0)), self.upper)
        self.population = _population(population, self)
        derived = self.population.derived_names if self.population is not None else ()
        #: indices of the sampled parameters: all but a centred population's derived effects
        self.free = np.array([j for j, n in enumerate(self.names) if n not in derived], dtype=int)
        self._derived = None if not derived else np.array([self.names.index(n) for n in derived])
        if derived:
            pop = self.population
            n_free = len(pop.effects) - len(derived)
            self._summed = np.array([self.names.index(e) for e in pop.effects[:n_free]])
            self._derived_map = derived_map(len(pop.effects), pop.covariate)

    @property
    def dim(self) -> int:
        """Number of parameters p (derived ones included)."""
        return len(self.parameters)

    @property
    def sampled_dim(self) -> int:
        """Number of sampled (free) parameters: the proposal's dimension."""
        return len(self.free)

    def complete(self, theta) -> np.ndarray:
        """``theta[N, p]`` with a centred population's derived effects set from the free ones:
        the last minus their sum, or about a trend the last two so that the effects also are
        orthogonal to the covariate (a copy; unchanged without one)."""
        theta = np.array(self._check(theta, "theta"), dtype=float)
        if self._derived is not None and len(self._derived) == 1:  # a plain sum: no BLAS rounding
            theta[:, self._derived[0]] = -np.sum(theta[:, self._summed], axis=1)
        elif self._derived is not None:
            theta[:, self._derived] = -theta[:, self._summed] @ self._derived_map.T
        return theta

    # --- transforms ---------------------------------------------------------------------------
    def _check(self, x, what):
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise InputError(f"{what} must have shape (N, {self.dim}), got {x.shape}")
        return x

    def to_unit(self, theta) -> np.ndarray:
        """Physical ``theta[N, p]`` -> unit coordinates ``u[N, p]`` (0 and 1 at the bounds)."""
        theta = self._check(theta, "theta")
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(self._log, np.log(np.where(self._log, theta, 1.0)), theta)
        return (s - self._a) / (self._b - self._a)

    def from_unit(self, u) -> np.ndarray:
        """Unit coordinates ``u[N, p]`` -> physical ``theta[N, p]`` (a derived effect is set
        from the free ones, whatever its own coordinate)."""
        u = self._check(u, "u")
        s = self._a + u * (self._b - self._a)
        s[:, self._log] = np.exp(s[:, self._log])
        return self.complete(s) if self._derived is not None else s

    def free_unit(self, theta) -> np.ndarray:
        """Physical ``theta[N, p]`` -> the free parameters' unit coordinates ``[N, sampled_dim]``:
        where the prior and proposal densities are defined."""
        u = self.to_unit(theta)
        # without a derived parameter the array itself: a column selection is a copy in another
        # memory order, whose BLAS sums in the mixture fit round differently (runs of spaces
        # without one stay bit-identical to before centred effects existed)
        return u if self._derived is None else u[:, self.free]

    def to_normalized(self, theta) -> np.ndarray:
        """Physical ``theta[N, p]`` -> normalised ``z = logit(u)`` of the free parameters
        ``[N, sampled_dim]`` (unbounded)."""
        return logit(self.free_unit(theta))

    def from_normalized(self, z) -> np.ndarray:
        """Normalised ``z[N, sampled_dim]`` -> physical ``theta[N, p]``."""
        z = np.asarray(z, dtype=float)
        if z.ndim != 2 or z.shape[1] != self.sampled_dim:
            raise InputError(f"z must have shape (N, {self.sampled_dim}), got {z.shape}")
        if self._derived is None:
            return self.from_unit(expit(z))
        u = np.full((z.shape[0], self.dim), 0.5)
        u[:, self.free] = expit(z)
        return self.from_unit(u)

    @staticmethod
    def log_jacobian_unit_to_normalized(u) -> np.ndarray:
        """``log |dz/du|`` per row of free unit coordinates: converts a density in z into a
        density in u."""
        u = np.asarray(u, dtype=float)
        return -np.sum(np.log(u) + np.log1p(-u), axis=1)

    def inside(self, theta) -> np.ndarray:
        """Boolean mask of rows strictly inside the bounds (in both theta and u)."""
        theta = self._check(theta, "theta")
        u = self.to_unit(theta)
        return (np.all((theta > self.lower) & (theta < self.upper), axis=1)
                & np.all((u > 0) & (u < 1), axis=1))

    def log_prior(self, theta) -> np.ndarray:
        """Log prior density in the free unit coordinates: 0 strictly inside the box, -inf
        outside; with a population, its effects' normal prior given the spread (normalised on
        their box; centred: the density of the free effects, -inf where the derived one is not
        minus their sum)."""
        theta = self._check(theta, "theta")
        inside = self.inside(theta)
        out = np.where(inside, 0.0, -np.inf)
        pop = self.population
        if pop is not None and inside.any():
            tau = theta[inside, self.names.index(pop.spread)]
            u = theta[inside][:, [self.names.index(e) for e in pop.effects]]
            out[inside] = pop.log_density(tau, u)
        return out

    def log_prior_draw(self, theta) -> np.ndarray:
        """Log density of a draw of the prior (:func:`population_quantiles`) in the free unit
        coordinates: the prior itself, but for centred effects untruncated (that draw can leave
        the box, where the prior is 0: such a row weighs 0, and no density goes unaccounted)."""
        pop = self.population
        if pop is None or not pop.centred:
            return self.log_prior(theta)
        theta = self._check(theta, "theta")
        tau = theta[:, self.names.index(pop.spread)]
        return pop.log_density(tau, theta[:, [self.names.index(e) for e in pop.effects]])

    # --- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain dict ``{"parameters": [{name, lower, upper, unit, scale}, ...]}`` (and
        ``"population"`` where there is one)."""
        d = {"parameters": [asdict(p) for p in self.parameters]}
        if self.population is not None:
            d["population"] = self.population.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ParameterSpace":
        """Inverse of :meth:`to_dict`."""
        if "parameters" not in d:
            raise ConfigError("missing key", key="parameters")
        return cls(d["parameters"], d.get("population"))

    def __repr__(self):
        return f"ParameterSpace({', '.join(self.names)})"


def _population(population, space):
    """The space's :class:`PopulationPrior`, checked against its parameters (None: none)."""
    from .population import PopulationPrior

    if population is None:
        return None
    pop = population if isinstance(population, PopulationPrior) else PopulationPrior(**population)
    missing = [n for n in (pop.spread, *pop.effects) if n not in space.names]
    if missing:
        raise ConfigError(f"population parameter(s) not in the space {list(space.names)}",
                          key="population", value=missing)
    i = space.names.index(pop.spread)
    if space.scales[i] != "linear" or space.lower[i] != 0.0:
        raise ConfigError("the spread's box must be linear from 0", key=f"parameters.{pop.spread}",
                          value=(space.lower[i], space.upper[i]))
    for name in pop.effects:
        j = space.names.index(name)
        bound = pop.derived_bounds.get(name, pop.bound)
        if space.scales[j] != "linear" or space.lower[j] != -bound or space.upper[j] != bound:
            raise ConfigError(f"an effect's box must be linear on (-{bound}, {bound})",
                              key=f"parameters.{name}", value=(space.lower[j], space.upper[j]))
    return pop


def initial_samples(space: ParameterSpace, n: int, seed, design: str = "halton") -> np.ndarray:
    """Scrambled quasi-random initial design: exactly ``n`` samples strictly inside the bounds.

    Parameters
    ----------
    space : ParameterSpace
    n : int
        Number of samples N >= 1.
    seed : int or numpy.random.SeedSequence or numpy.random.Generator
        Seeds the scrambling (GrainLearning's unscrambled Halton puts sample 0 on the lower corner).
    design : {"halton", "sobol"}
        Scrambled Halton works for any N; Sobol' is best balanced for N a power of 2.

    Returns
    -------
    numpy.ndarray, shape (n, p)
        Physical parameter values; uniform in unit coordinates (log-uniform for log scales), also
        for a population's effects (a draw of the population prior itself was tried and stalls the
        tempering of the PA12 replicates: docs/calibration.md, "Pairs that differ").
    """
    if int(n) != n or n < 1:
        raise InputError(f"n (number of samples) must be a positive integer, got {n!r}")
    n = int(n)
    rng = np.random.default_rng(seed)
    if design == "halton":
        engine = qmc.Halton(d=space.sampled_dim, scramble=True, seed=rng)
    elif design == "sobol":
        engine = qmc.Sobol(d=space.sampled_dim, scramble=True, seed=rng)
    else:
        raise ConfigError("initial design must be 'halton' or 'sobol'", key="initial_design",
                          value=design)
    kept = []
    count = 0
    while count < n:  # continue the sequence until n points lie strictly inside
        # Sobol' warns for non-power-of-2 draws; we accept the minor loss of balance.
        u = np.full((n - count, space.dim), 0.5)
        u[:, space.free] = _draw(engine, n - count)
        theta = space.from_unit(u)
        theta = theta[space.inside(theta)]
        kept.append(theta)
        count += len(theta)
    return np.concatenate(kept)[:n]


def _draw(engine, m):
    import warnings
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*balance properties of Sobol.*")
        return engine.random(m)


def population_quantiles(space: ParameterSpace, theta: np.ndarray) -> np.ndarray:
    """Rows ``theta[N, p]`` with their effects mapped from uniform to the population's prior: the
    prior transform of a nested sampler (``benchmarks/pooled_reference.py``).

    The effect coordinate ``v`` in (0, 1) of a row with spread ``tau`` becomes
    ``u = tau * Phi^-1(Phi(-U/tau) + v (1 - 2 Phi(-U/tau)))``: inverse-CDF sampling of the normal
    truncated to (-U, U). Rows uniform on the box become a draw of the whole prior.
    """
    pop = space.population
    out = theta.copy()
    tau = theta[:, space.names.index(pop.spread)]
    unit = space.to_unit(theta)
    if pop.centred:
        return _centred_quantiles(space, out, tau, unit)
    p0 = ndtr(-pop.bound / tau)
    for name in pop.effects:
        j = space.names.index(name)
        v = unit[:, j]
        out[:, j] = tau * ndtri(p0 + v * (1.0 - 2.0 * p0))
    return out


def _centred_quantiles(space, theta, tau, unit):
    """:func:`population_quantiles` for centred effects: the free ones' unit coordinates through
    the standard normal quantile and the factor of their covariance, ``u = tau L z`` with ``L L^T``
    the free block of the projection onto the constraints' complement
    (:func:`sintercal.centring.free_covariance`: ``I - 1 1^T / n`` without a trend), the derived
    ones set from them. This draws the untruncated prior; a row that leaves the box has prior
    density 0."""
    pop = space.population
    n_free = len(pop.effects) - len(pop.derived_names)
    free = [space.names.index(e) for e in pop.effects[:n_free]]
    factor = np.linalg.cholesky(free_covariance(len(pop.effects), pop.covariate))
    theta[:, free] = tau[:, None] * (ndtri(unit[:, free]) @ factor.T)
    return space.complete(theta)
