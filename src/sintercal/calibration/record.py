"""The state of one iteration as plain data (what a pipeline job reads and writes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .posterior import PosteriorSummary
from .proposal import Mixture


@dataclass
class IterationRecord:
    """One iteration: its samples and proposal, then (once simulated) its analysis.

    Attributes
    ----------
    iteration : int
    samples : numpy.ndarray, shape (N, p)
        Physical parameter values.
    log_proposal : numpy.ndarray, shape (N,)
        Log density of the generating proposal in unit coordinates (0 for the initial design).
    proposal : Mixture or None
        The generating mixture in normalised coordinates; None for the initial design.
    root_seed : int
        The run's root seed; all randomness of this iteration derives from (root_seed, iteration).
    random_state : int
        The derived seed of the mixture fit that produced ``proposal`` (-1 for the initial design).
    simulations : dict or None
        ``{experiment: (sim_times, curves[N, d, T_sim])}`` as returned by the model.
    chi2 : numpy.ndarray or None, shape (N,)
        Sigma-free misfit (NaN: failed sample); ``n_data`` and ``log_det`` complete the likelihood.
    sigma, ess, ess_target, reachable
        Chosen noise multiplier (``grainlearning``; NaN for ``bayesian``), achieved normalised ESS,
        its target, whether the target was reachable.
    beta : float or None
        Tempering exponent of the likelihood (``bayesian``; 1 is the posterior; NaN for
        ``grainlearning``).
    ess_pooled : float or None
        Absolute ESS ``1 / sum w^2`` of the pooled weights.
    log_evidence, log_evidence_se : float or None
        ``log Z`` of the pooled samples at beta = 1 and its Monte-Carlo standard error
        (``bayesian``).
    weights : numpy.ndarray or None, shape (N_tot,)
        Normalised deterministic-mixture importance weights of the samples of iterations
        0..iteration pooled in iteration order (0 for failed samples); the next proposal is
        fitted to them and the posterior summarises them.
    log_likelihood : numpy.ndarray or None, shape (N,)
        Of this iteration's samples at ``sigma``.
    posterior : PosteriorSummary or None
        Pooled deterministic-mixture posterior over iterations 0..iteration at ``sigma``.
    converged : bool or None
        ``bayesian``: beta = 1 and ``ess_pooled >= posterior_ess`` (the run is done);
        ``grainlearning``: sigma below ``sigma_tol`` or the mean settled.
    densities : dict or None
        The cluster path's share of the proposals' densities at the pooled samples
        (:meth:`~sintercal.calibration.posterior.ProposalDensities.increment`: ``block`` and
        ``row``), so that the next analysis job does not evaluate the earlier ones again; None
        on the local path, which keeps them in memory.
    """

    iteration: int
    samples: np.ndarray
    log_proposal: np.ndarray
    proposal: Mixture | None = None
    root_seed: int = 0
    random_state: int = -1
    simulations: dict | None = None
    chi2: np.ndarray | None = None
    n_data: int = 0
    log_det: float = 0.0
    sigma: float | None = None
    ess: float | None = None
    ess_target: float | None = None
    reachable: bool | None = None
    beta: float | None = None
    ess_pooled: float | None = None
    log_evidence: float | None = None
    log_evidence_se: float | None = None
    weights: np.ndarray | None = None
    log_likelihood: np.ndarray | None = None
    posterior: PosteriorSummary | None = None
    converged: bool | None = None
    densities: dict | None = None

    @property
    def n_samples(self) -> int:
        return int(self.samples.shape[0])

    @property
    def analysed(self) -> bool:
        return self.weights is not None

    @property
    def at_posterior(self) -> bool:
        """The pooled weights are the posterior's (beta = 1), not a tempered stage."""
        return self.beta is not None and self.beta == 1.0

    @property
    def n_components(self) -> int:
        """Gaussians of the generating proposal, defensive copies included (0: initial design)."""
        return 0 if self.proposal is None else self.proposal.n_components
