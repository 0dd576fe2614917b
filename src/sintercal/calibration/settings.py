"""Filter settings: GrainLearning's knob names, validated, with dict/YAML symmetry."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from sintercal.errors import ConfigError

from .likelihood import COV_SCALES
from .proposal import COVARIANCE_TYPES

#: designs of iteration 0 under a population prior
FIRST_DESIGNS = ("uniform", "prior")
from .sigma import check_ess_target

#: likelihood models of :class:`FilterSettings`
LIKELIHOODS = ("bayesian", "grainlearning")


@dataclass
class FilterSettings:
    """Settings of the iterative Bayesian filter (defaults: the paper's runs, docs/calibration.md "Settings").

    Attributes
    ----------
    likelihood : {"bayesian", "grainlearning"}
        ``bayesian``: each series' own noise model (fixed or marginalised sigma, optional AR(1)
        correlation), tempered by beta from 0 to 1; the last iteration is the posterior.
        ``grainlearning``: the paper's relative covariance ``sigma * W S`` with sigma chosen for the
        ESS target every iteration -- a tempered distribution, not a posterior.
    n_samples : int
        Samples per iteration N (exactly N every iteration).
    ess_target : float
        Target normalised effective sample size in (0, 1): picks beta (bayesian) or sigma.
    posterior_ess : float
        ``bayesian``: once beta = 1, iterations continue until the pooled ESS (absolute) reaches
        this floor.
    cov_scale : {"max", "per_step"}
        Covariance scaling ``S_t`` (GrainLearning's ``scale_cov_with_max`` True / False).
    per_step_floor : float
        Floor of ``|y|`` relative to its maximum for ``cov_scale="per_step"``.
    sigma_fixed : float or None
        Known noise: use this sigma instead of solving for the ESS target.
    sigma_tol : float
        Converged when sigma < sigma_tol.
    mean_tol : float
        ... or when the posterior mean moves less than this (unit coordinates, max over
        parameters) between iterations.
    max_num_components, weight_concentration_prior, covariance_type, n_init
        Gaussian-mixture proposal (GrainLearning's names; ``None`` concentration means 1/K).
    covariance_floor : float
        Minimum component variance relative to the ensemble variance, per dimension.
    expand_factor : int
        Copies per sample and unit weight when fitting the mixture.
    defensive_fraction, defensive_scale : float
        Weight share and covariance factor of the widened copy of every fitted component
        (defensive importance sampling; ``defensive_fraction=0`` disables it).
    max_iter, tol, init_params
        ``BayesianGaussianMixture`` fit controls.
    initial_design : {"halton", "sobol"}
        Scrambled quasi-random design of iteration 0.
    first_design : {"uniform", "prior"}
        Iteration 0 of a space with a population: uniform on the box (default), or a draw of the
        population prior (each row's effects through the quantile of N(0, tau^2) given its tau),
        which bounds the pooled weights (docs/calibration.md, "Pairs that differ"). Without a
        population both are the uniform design.
    pileup_edge, pileup_mass : float
        Bound pile-up warning thresholds (see :func:`.posterior.summarize`).
    """

    likelihood: str = "bayesian"
    n_samples: int = 80
    ess_target: float = 0.3
    posterior_ess: float = 200.0
    cov_scale: str = "max"
    per_step_floor: float = 1e-3
    sigma_fixed: float | None = None
    sigma_tol: float = 1e-3
    mean_tol: float = 1e-3
    max_num_components: int = 2
    weight_concentration_prior: float | None = None
    covariance_type: str = "full"
    n_init: int = 1
    covariance_floor: float = 1e-2
    expand_factor: int = 10
    defensive_fraction: float = 0.1
    defensive_scale: float = 4.0
    max_iter: int = 100
    tol: float = 1e-3
    init_params: str = "kmeans"
    initial_design: str = "halton"
    first_design: str = "uniform"
    pileup_edge: float = 0.02
    pileup_mass: float = 0.25

    def __post_init__(self):
        check_ess_target(self.ess_target)
        for key in ("n_samples", "max_num_components", "n_init", "expand_factor", "max_iter"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError("must be a positive integer", key=key, value=v)
        if self.n_samples < 2:
            raise ConfigError("must be >= 2", key="n_samples", value=self.n_samples)
        if self.likelihood not in LIKELIHOODS:
            raise ConfigError(f"must be one of {LIKELIHOODS}", key="likelihood",
                              value=self.likelihood)
        if (isinstance(self.posterior_ess, bool) or not isinstance(self.posterior_ess, (int, float))
                or not self.posterior_ess >= 1):
            raise ConfigError("must be a number >= 1", key="posterior_ess", value=self.posterior_ess)
        if self.cov_scale not in COV_SCALES:
            raise ConfigError(f"must be one of {COV_SCALES}", key="cov_scale",
                              value=self.cov_scale)
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ConfigError(f"must be one of {COVARIANCE_TYPES}", key="covariance_type",
                              value=self.covariance_type)
        if self.initial_design not in ("halton", "sobol"):
            raise ConfigError("must be 'halton' or 'sobol'", key="initial_design",
                              value=self.initial_design)
        if self.first_design not in FIRST_DESIGNS:
            raise ConfigError(f"must be one of {FIRST_DESIGNS}", key="first_design",
                              value=self.first_design)
        positive = ["per_step_floor", "sigma_tol", "mean_tol", "covariance_floor", "tol"]
        if self.sigma_fixed is not None:
            positive.append("sigma_fixed")
        if self.weight_concentration_prior is not None:
            positive.append("weight_concentration_prior")
        for key in positive:
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
                raise ConfigError("must be a positive number", key=key, value=v)
        if not (isinstance(self.defensive_fraction, (int, float))
                and 0 <= self.defensive_fraction < 1):
            raise ConfigError("must be in [0, 1)", key="defensive_fraction",
                              value=self.defensive_fraction)
        if not (isinstance(self.defensive_scale, (int, float)) and self.defensive_scale >= 1):
            raise ConfigError("must be >= 1", key="defensive_scale", value=self.defensive_scale)
        if not 0 < self.pileup_edge < 0.5 or not 0 < self.pileup_mass < 1:
            raise ConfigError("pileup_edge must be in (0, 0.5) and pileup_mass in (0, 1)",
                              key="pileup_edge", value=(self.pileup_edge, self.pileup_mass))

    def to_dict(self) -> dict:
        """Plain dict of every setting (YAML/JSON serialisable) but ``first_design``, which a run's
        store records in its own metadata entry (:func:`.store.run_metadata`), so that the runs
        of every other design keep their key."""
        d = asdict(self)
        d.pop("first_design")
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "FilterSettings":
        """Build from a (partial) dict; unknown keys raise :class:`ConfigError`."""
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown filter setting(s); known: {sorted(known)}",
                              key=unknown[0], value=d[unknown[0]])
        return cls(**d)
