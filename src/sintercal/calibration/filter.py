"""Orchestration of the iterative Bayesian filter.

The step functions work on plain data so that a pipeline can run each one as a separate job:

* :func:`start` -- iteration 0: the scrambled initial design;
* :func:`analyse` -- misfit, sigma for the ESS target, weights, pooled posterior, convergence;
* :func:`propose` -- fit the mixture to the weights and draw the next iteration's samples.

:class:`IterativeFilter` chains them around a batch model and persists every iteration to HDF5 so
that a run resumes (and extends) without redoing finished iterations.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from sintercal.errors import ConfigError, InputError

from .likelihood import Misfit, compute_log_likelihood, compute_misfit, counted_points
from .observations import Observations
from .posterior import ProposalDensities, log_mixture_density, summarize
from .proposal import PRIOR_DESIGN, draw_samples, fit_proposal, log_proposal_density
from .record import IterationRecord
from .settings import FilterSettings
from .sigma import solve_sigma
from .space import ParameterSpace, initial_samples, population_quantiles
from .tempering import batch_error, iteration_log_evidence, log_evidence, solve_beta
from .store import DirectoryStore, run_metadata
from .weights import effective_sample_size, normalize_log_weights

log = logging.getLogger("sintercal.calibration")


def iteration_seeds(root_seed: int, iteration: int):
    """Random generator for drawing and the integer seed of the mixture fit of an iteration.

    Both derive from ``SeedSequence(root_seed, spawn_key=(iteration, stream))``, so any job can
    rebuild them from the root seed and the iteration index alone.
    """
    rng = np.random.default_rng(np.random.SeedSequence(root_seed, spawn_key=(iteration, 0)))
    random_state = int(np.random.SeedSequence(root_seed, spawn_key=(iteration, 1))
                       .generate_state(1)[0] & 0x7FFFFFFF)
    return rng, random_state


def start(space: ParameterSpace, settings: FilterSettings, seed: int = 0) -> IterationRecord:
    """Iteration 0: ``settings.n_samples`` scrambled quasi-random samples (uniform proposal), or,
    with a population and ``settings.first_design == "prior"``, their effects mapped onto the
    population prior (:func:`~.space.population_quantiles`; proposal :data:`PRIOR_DESIGN`)."""
    rng, _ = iteration_seeds(seed, 0)
    theta = initial_samples(space, settings.n_samples, rng, settings.initial_design)
    if settings.first_design == "prior" and space.population is not None:
        theta = population_quantiles(space, theta)
        return IterationRecord(0, theta, space.log_prior(theta), PRIOR_DESIGN, int(seed), -1)
    return IterationRecord(0, theta, np.zeros(len(theta)), None, int(seed), -1)


def _check_samples(space, record):
    s = np.asarray(record.samples, dtype=float)
    if s.ndim != 2 or s.shape[1] != space.dim:
        raise InputError(f"samples of iteration {record.iteration} must have shape "
                         f"(N, {space.dim}), got {s.shape}")
    if np.asarray(record.log_proposal).shape != (s.shape[0],):
        raise InputError(f"log_proposal of iteration {record.iteration} must have shape "
                         f"({s.shape[0]},), got {np.shape(record.log_proposal)}")


def _pooled(record, history):
    """The analysed iterations before ``record`` plus ``record`` itself, in iteration order."""
    past = sorted((h for h in history if h.analysed and h.iteration < record.iteration),
                  key=lambda h: h.iteration)
    if [h.iteration for h in past] != list(range(record.iteration)):
        raise InputError(f"iteration {record.iteration} needs the analysed iterations "
                         f"0..{record.iteration - 1} as history, got "
                         f"{[h.iteration for h in past]}")
    return past + [record]


def analyse(space: ParameterSpace, observations: Observations, settings: FilterSettings,
            record: IterationRecord, simulations: dict | None = None,
            history=(), densities: ProposalDensities | None = None) -> IterationRecord:
    """Weight one simulated iteration and update the pooled posterior.

    All iterations so far are pooled with deterministic-mixture weights
    ``w ∝ prior L^beta / sum_k (N_k / N_tot) q_k`` (``bayesian``: beta solved for the ESS target,
    never decreasing, 1 once reachable) or ``w ∝ prior L_sigma / ...`` (``grainlearning``: sigma
    solved for the ESS target). The ESS is ``1 / (N sum w^2)`` with N the samples per iteration.

    Parameters
    ----------
    space, observations, settings
    record : IterationRecord
        This iteration's samples and ``log_proposal`` (and optionally its simulations).
    simulations : dict, optional
        ``{experiment: (sim_times[T_sim], curves[N, d, T_sim])}``; default ``record.simulations``.
    history : sequence of IterationRecord
        The analysed previous iterations (their samples, likelihoods and proposals).
    densities : ProposalDensities, optional
        Memo of the proposals' densities at the pooled samples, kept by a caller that analyses
        iteration after iteration (the same weights, without recomputing the earlier blocks).

    Returns
    -------
    IterationRecord
        A copy of ``record`` with likelihood, beta or sigma, ESS, pooled weights, posterior,
        evidence and ``converged`` set.
    """
    _check_samples(space, record)
    sims = record.simulations if simulations is None else simulations
    if sims is None:
        raise InputError(f"iteration {record.iteration} has no simulations to analyse")
    pool = _pooled(record, history)
    samples = [h.samples for h in pool]
    theta = np.concatenate(samples)
    log_prior = space.log_prior(theta)
    log_base = log_prior - log_mixture_density(space, samples, [h.proposal for h in pool],
                                               densities)
    n = record.n_samples
    if settings.likelihood == "bayesian":
        return _analyse_tempered(space, observations, settings, record, sims, pool, theta,
                                 log_prior, log_base)
    misfit = compute_misfit(observations, sims, record.n_samples, settings.cov_scale,
                            settings.per_step_floor)
    chi2 = np.concatenate([h.chi2 for h in pool[:-1]] + [misfit.chi2])
    if settings.sigma_fixed is not None:  # known noise
        sigma, reachable = settings.sigma_fixed, True
    else:
        sol = solve_sigma(chi2, log_base, settings.ess_target, n_ref=n)
        sigma, reachable = sol.sigma, sol.reachable
    ll = Misfit(chi2, misfit.n_data, misfit.log_det).log_likelihood(sigma)
    log_w = log_base + ll
    w = normalize_log_weights(log_w)
    post = summarize(space, theta, log_w, log_prior + ll, settings.pileup_edge,
                     settings.pileup_mass)
    converged = sigma < settings.sigma_tol
    if len(pool) > 1 and pool[-2].posterior is not None:
        move = np.max(np.abs(space.to_unit(post.mean[None]) -
                             space.to_unit(pool[-2].posterior.mean[None])))
        converged = converged or bool(move < settings.mean_tol)
    return dataclasses.replace(
        record, simulations=sims, chi2=misfit.chi2, n_data=misfit.n_data,
        log_det=misfit.log_det, sigma=float(sigma),
        ess=effective_sample_size(w) * w.size / n, ess_target=settings.ess_target,
        reachable=bool(reachable), weights=w, log_likelihood=ll[-n:], posterior=post,
        converged=bool(converged), beta=float("nan"), ess_pooled=effective_sample_size(w) * w.size)


def _analyse_tempered(space, observations, settings, record, sims, pool, theta, log_prior,
                      log_base):
    """:func:`analyse` for the ``bayesian`` likelihood (its own noise model per series)."""
    n = record.n_samples
    ll_new = compute_log_likelihood(observations, sims, n)
    ll = np.concatenate([h.log_likelihood for h in pool[:-1]] + [ll_new])
    beta_prev = pool[-2].beta if len(pool) > 1 else 0.0
    sol = solve_beta(ll, log_base, beta_prev, settings.ess_target, n_ref=n)
    # a failed sample weighs exactly 0, at beta = 0 too (0 * -inf would be NaN)
    with np.errstate(invalid="ignore"):
        log_w = np.where(np.isfinite(ll), log_base + sol.beta * ll, -np.inf)
    w = normalize_log_weights(log_w)
    post = summarize(space, theta, log_w, log_prior + ll, settings.pileup_edge,
                     settings.pileup_mass, warn=False)
    ev = log_evidence(ll, log_base)
    mc_error = ev.mc_error
    if sol.beta == 1.0:  # the spread between the proposals at the posterior, where there are two
        at_one = [(h.samples, h.log_proposal, h.log_likelihood) for h in pool[:-1] if h.beta == 1.0]
        at_one.append((record.samples, record.log_proposal, ll_new))
        between = batch_error([iteration_log_evidence(space.log_prior(s), q, l) for s, q, l in at_one])
        mc_error = float(np.nanmax([mc_error, between]))
    ess_pooled = effective_sample_size(w) * w.size
    return dataclasses.replace(
        record, simulations=sims, chi2=np.where(np.isfinite(ll_new), -2.0 * ll_new, np.nan),
        n_data=counted_points(observations), log_det=0.0, sigma=float("nan"),
        ess=sol.ess, ess_target=settings.ess_target, reachable=sol.beta == 1.0, weights=w,
        log_likelihood=ll_new, posterior=post, beta=sol.beta, ess_pooled=float(ess_pooled),
        log_evidence=ev.log_evidence, log_evidence_se=mc_error,
        converged=bool(sol.beta == 1.0 and ess_pooled >= settings.posterior_ess))


def propose(space: ParameterSpace, settings: FilterSettings, record: IterationRecord,
            history=(), seed: int | None = None) -> IterationRecord:
    """Fit the mixture to the pooled weighted samples and draw the next N samples.

    Parameters
    ----------
    record : IterationRecord
        The analysed iteration (its ``weights`` cover all pooled samples).
    history : sequence of IterationRecord
        The same previous iterations that :func:`analyse` was given.
    seed : int, optional
        Root seed (default: the record's); the seeds derive from ``(seed, iteration + 1)``.

    Logs the iteration's INFO line.
    """
    if not record.analysed:
        raise InputError(f"iteration {record.iteration} must be analysed before proposing")
    pool = _pooled(record, history)
    theta = np.concatenate([h.samples for h in pool])
    if record.weights.shape != (len(theta),):
        raise InputError(f"iteration {record.iteration} has {record.weights.size} pooled "
                         f"weights but history + record hold {len(theta)} samples; pass the "
                         "history that analyse() was given")
    seed = record.root_seed if seed is None else int(seed)
    k = record.iteration + 1
    rng, random_state = iteration_seeds(seed, k)
    mixture = fit_proposal(
        space.to_normalized(theta), record.weights,
        max_num_components=settings.max_num_components,
        weight_concentration_prior=settings.weight_concentration_prior,
        covariance_type=settings.covariance_type, n_init=settings.n_init,
        random_state=random_state, covariance_floor=settings.covariance_floor,
        expand_factor=settings.expand_factor, max_iter=settings.max_iter, tol=settings.tol,
        init_params=settings.init_params,
        # The floor is relative to the current proposal's spread, not the pooled (wider) one.
        scale=np.std(space.to_normalized(record.samples), axis=0),
        n_copies=settings.expand_factor * settings.n_samples,
        defensive_fraction=settings.defensive_fraction,
        defensive_scale=settings.defensive_scale)
    new = draw_samples(space, mixture, settings.n_samples, rng)
    log.debug("iteration %d: %s; next proposal: %d components", record.iteration,
             iteration_line(record), _n_fitted(mixture, settings))
    return IterationRecord(k, new, log_proposal_density(space, mixture, new), mixture,
                           seed, random_state)


def _log_progress(record, wall_s):
    log.info("iteration %d: %s; %.1f s", record.iteration, iteration_line(record), wall_s)


def iteration_line(record) -> str:
    """One human-readable line of an analysed iteration (beta or sigma, ESS, evidence)."""
    failed = int(np.sum(~np.isfinite(record.chi2)))
    head = f"N={record.n_samples}" + (f" ({failed} failed)" if failed else "")
    if record.beta is not None and np.isfinite(record.beta):
        return (f"{head} beta={record.beta:.4g} ESS={record.ess:.3f} (target "
                f"{record.ess_target:.3f}) pooled ESS={record.ess_pooled:.0f} "
                f"log Z={record.log_evidence:.2f} ± {record.log_evidence_se:.2f}")
    return (f"{head} sigma={record.sigma:.6g} ESS={record.ess:.4f} (target "
            f"{record.ess_target:.4f}) converged={record.converged}")


def _n_fitted(mixture, settings):
    """Fitted components, not counting their defensive copies."""
    return mixture.n_components // 2 if settings.defensive_fraction > 0 else mixture.n_components


def filter_step(space, observations, settings, record, simulations=None, history=(),
                seed=None):
    """:func:`analyse` then :func:`propose`; returns ``(analysed_record, next_record)``."""
    done = analyse(space, observations, settings, record, simulations, history)
    return done, propose(space, settings, done, history, seed)


class IterativeFilter:
    """The iterative Bayesian filter around a batch model.

    Parameters
    ----------
    space : ParameterSpace
    observations : Observations or Experiment or sequence of Experiment
    settings : FilterSettings or dict, optional
    seed : int
        Root seed; every iteration's randomness derives from it and the iteration index.
    """

    def __init__(self, space, observations, settings=None, seed: int = 0):
        self.space = space
        self.observations = (observations if isinstance(observations, Observations)
                             else Observations(observations))
        self.settings = (settings if isinstance(settings, FilterSettings)
                         else FilterSettings.from_dict(settings))
        self.seed = int(seed)
        self.records: list[IterationRecord] = []

    def _open_store(self, store):
        """Records of an existing store (checked against this run's settings), or []."""
        meta = run_metadata(self.space, self.observations, self.settings, self.seed)
        if store is None:
            return []
        if not store.exists():
            store.write_metadata(meta)
            return []
        old = store.read_metadata()
        for key, value in meta.items():
            if key in old and old[key] != value:
                raise ConfigError("store was written by a run with a different value; use a "
                                  "new store to change it", file=str(store.metadata_path), key=key)
        return store.read()

    def run(self, model, max_iterations: int, store=None, progress=None) -> list[IterationRecord]:
        """Run (or resume) the filter.

        ``bayesian`` likelihood: iterate until beta = 1 and the pooled ESS reaches
        ``settings.posterior_ess`` (the record's ``converged``), at most ``max_iterations``;
        stopping short logs a warning and leaves ``converged`` False. ``grainlearning``: exactly
        ``max_iterations`` iterations (the paper's fixed count).

        Parameters
        ----------
        model : callable
            ``model(theta[N, p]) -> {experiment: (sim_times[T_sim], curves[N, d, T_sim])}``.
        max_iterations : int
            Most analysed iterations (paper: 6).
        store : path or DirectoryStore, optional
            Folder of one atomically replaced HDF5 file per iteration; finished steps are read
            back, not recomputed, so a killed run resumes where it stopped.
        progress : callable, optional
            ``progress(record, wall_s)`` after each analysed iteration (default: an INFO line).

        Returns
        -------
        list of IterationRecord
            The analysed iterations, followed by the proposed next one unless the run converged
            (at most ``max_iterations`` analysed ones, also from a store that a longer run left).
        """
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise InputError(f"max_iterations must be a positive integer, got {max_iterations!r}")
        if store is not None and not isinstance(store, DirectoryStore):
            store = DirectoryStore(store)
        records = self._open_store(store) or self.records
        densities = ProposalDensities()

        def save(rec):
            if store is not None:
                store.write(rec, self.space)

        if not records:
            records = [start(self.space, self.settings, self.seed)]
            save(records[0])
        k = 0
        while k < int(max_iterations):
            if k == len(records):  # interrupted between analysis and proposal
                records.append(propose(self.space, self.settings, records[k - 1],
                                       records[:k - 1], self.seed))
                save(records[k])
            rec = records[k]
            if not rec.analysed:
                t0 = time.perf_counter()
                fresh = rec.simulations is None
                if fresh:
                    rec.simulations = model(rec.samples)
                try:
                    records[k] = analyse(self.space, self.observations, self.settings, rec,
                                         history=records[:k], densities=densities)
                except BaseException:
                    # keep the expensive simulations when the analysis fails or is interrupted;
                    # a finished analysis writes them once, with it
                    if fresh:
                        save(rec)
                    raise
                save(records[k])
                (progress or _log_progress)(records[k], time.perf_counter() - t0)
            if self._done(records[k]):
                del records[k + 1:]
                break
            if k + 1 == len(records):  # the next proposal, so that a longer run extends this one
                records.append(propose(self.space, self.settings, records[k], records[:k],
                                       self.seed))
                save(records[k + 1])
            k += 1
        # a store from a longer run holds more: this run's result is its first max_iterations
        # iterations (and the proposal after them), as a run of this length from scratch gives
        cap = int(max_iterations)
        del records[cap + 1:]
        if len(records) > cap and records[cap].analysed:
            del records[cap:]
        last = [r for r in records if r.analysed][-1]
        if self.settings.likelihood == "bayesian" and not last.converged:
            log.warning("stopped after %d iterations short of the posterior: %s (beta = 1 with "
                        "pooled ESS >= %g needed; raise iterations)", last.iteration + 1,
                        iteration_line(last), self.settings.posterior_ess)
        if last.posterior is not None and last.posterior.at_bound:
            log.warning("posterior mass piles up against a bound for %s: widen the box",
                        list(last.posterior.at_bound))
        self.records = records
        return records

    def _done(self, record) -> bool:
        return self.settings.likelihood == "bayesian" and bool(record.converged)

    @property
    def analysed(self) -> list[IterationRecord]:
        return [r for r in self.records if r.analysed]

    @property
    def posterior(self):
        """Posterior summary of the last analysed iteration."""
        return self.analysed[-1].posterior
