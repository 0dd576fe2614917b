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
from pathlib import Path

import numpy as np

from sintercal.errors import ConfigError, InputError

from .likelihood import Misfit, compute_misfit
from .observations import Observations
from .posterior import deterministic_mixture_log_weights, summarize
from .proposal import draw_samples, fit_proposal, log_proposal_density
from .record import IterationRecord
from .settings import FilterSettings
from .sigma import solve_sigma
from .space import ParameterSpace, initial_samples
from .store import read_metadata, read_records, run_metadata, write_metadata, write_record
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
    """Iteration 0: ``settings.n_samples`` scrambled quasi-random samples (uniform proposal)."""
    rng, _ = iteration_seeds(seed, 0)
    theta = initial_samples(space, settings.n_samples, rng, settings.initial_design)
    return IterationRecord(0, theta, np.zeros(len(theta)), None, int(seed), -1)


def _check_samples(space, record):
    s = np.asarray(record.samples, dtype=float)
    if s.ndim != 2 or s.shape[1] != space.dim:
        raise InputError(f"samples of iteration {record.iteration} must have shape "
                         f"(N, {space.dim}), got {s.shape}")
    if np.asarray(record.log_proposal).shape != (s.shape[0],):
        raise InputError(f"log_proposal of iteration {record.iteration} must have shape "
                         f"({s.shape[0]},), got {np.shape(record.log_proposal)}")


def analyse(space: ParameterSpace, observations: Observations, settings: FilterSettings,
            record: IterationRecord, simulations: dict | None = None,
            history=()) -> IterationRecord:
    """Weight one simulated iteration and update the posterior.

    Parameters
    ----------
    space, observations, settings
    record : IterationRecord
        This iteration's samples and ``log_proposal`` (and optionally its simulations).
    simulations : dict, optional
        ``{experiment: (sim_times[T_sim], curves[N, d, T_sim])}``; default ``record.simulations``.
    history : sequence of IterationRecord
        The analysed previous iterations (for the pooled posterior and the convergence check).

    Returns
    -------
    IterationRecord
        A copy of ``record`` with misfit, sigma, ESS, weights, posterior and ``converged`` set.
    """
    _check_samples(space, record)
    sims = record.simulations if simulations is None else simulations
    if sims is None:
        raise InputError(f"iteration {record.iteration} has no simulations to analyse")
    misfit = compute_misfit(observations, sims, record.n_samples, settings.cov_scale,
                            settings.per_step_floor)
    log_base = space.log_prior(record.samples) - record.log_proposal
    if settings.sigma_fixed is not None:  # known noise
        sigma = settings.sigma_fixed
        reachable = True
    else:
        sol = solve_sigma(misfit.chi2, log_base, settings.ess_target)
        sigma, reachable = sol.sigma, sol.reachable
    ll = misfit.log_likelihood(sigma)
    w = normalize_log_weights(log_base + ll)
    past = [h for h in history if h.analysed and h.iteration < record.iteration]
    ll_all = np.concatenate([Misfit(h.chi2, h.n_data, h.log_det).log_likelihood(sigma)
                             for h in past] + [ll])
    samples = [h.samples for h in past] + [record.samples]
    theta = np.concatenate(samples)
    log_w = deterministic_mixture_log_weights(
        space, samples, [h.proposal for h in past] + [record.proposal], ll_all)
    post = summarize(space, theta, log_w, space.log_prior(theta) + ll_all,
                     settings.pileup_edge, settings.pileup_mass)
    converged = sigma < settings.sigma_tol
    if past and past[-1].posterior is not None:
        move = np.max(np.abs(space.to_unit(post.mean[None]) -
                             space.to_unit(past[-1].posterior.mean[None])))
        converged = converged or bool(move < settings.mean_tol)
    return dataclasses.replace(
        record, simulations=sims, chi2=misfit.chi2, n_data=misfit.n_data,
        log_det=misfit.log_det, sigma=float(sigma), ess=effective_sample_size(w),
        ess_target=settings.ess_target, reachable=bool(reachable), weights=w,
        log_likelihood=ll, posterior=post, converged=bool(converged))


def propose(space: ParameterSpace, settings: FilterSettings, record: IterationRecord,
            seed: int | None = None) -> IterationRecord:
    """Fit the mixture to an analysed iteration's weights and draw the next N samples.

    The seeds derive from ``(seed, record.iteration + 1)`` (``seed`` defaults to the record's root
    seed). Logs the iteration's INFO line.
    """
    if not record.analysed:
        raise InputError(f"iteration {record.iteration} must be analysed before proposing")
    seed = record.root_seed if seed is None else int(seed)
    k = record.iteration + 1
    rng, random_state = iteration_seeds(seed, k)
    mixture = fit_proposal(
        space.to_normalized(record.samples), record.weights,
        max_num_components=settings.max_num_components,
        weight_concentration_prior=settings.weight_concentration_prior,
        covariance_type=settings.covariance_type, n_init=settings.n_init,
        random_state=random_state, covariance_floor=settings.covariance_floor,
        expand_factor=settings.expand_factor, max_iter=settings.max_iter, tol=settings.tol,
        init_params=settings.init_params)
    theta = draw_samples(space, mixture, settings.n_samples, rng)
    log.info("iteration %d: N=%d sigma=%.6g ESS=%.4f (target %.4f) components=%d converged=%s",
             record.iteration, record.n_samples, record.sigma, record.ess, record.ess_target,
             mixture.n_components, record.converged)
    return IterationRecord(k, theta, log_proposal_density(space, mixture, theta), mixture,
                           seed, random_state)


def filter_step(space, observations, settings, record, simulations=None, history=(),
                seed=None):
    """:func:`analyse` then :func:`propose`; returns ``(analysed_record, next_record)``."""
    done = analyse(space, observations, settings, record, simulations, history)
    return done, propose(space, settings, done, seed)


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
        meta = run_metadata(self.space, self.observations, self.settings, self.seed)
        if store is None:
            return []
        if not Path(store).exists():
            write_metadata(store, meta)
            return []
        old = read_metadata(store)
        for key, value in meta.items():
            if key in old and old[key] != value:
                raise ConfigError("store was written by a run with a different value; use a "
                                  "new store to change it", file=str(store), key=key)
        return read_records(store)

    def run(self, model, n_iterations: int, store=None) -> list[IterationRecord]:
        """Run (or resume/extend) the filter until ``n_iterations`` are analysed.

        Parameters
        ----------
        model : callable
            ``model(theta[N, p]) -> {experiment: (sim_times[T_sim], curves[N, d, T_sim])}``.
        n_iterations : int
            Total number of analysed iterations wanted (paper: 6).
        store : path, optional
            HDF5 file; existing iterations are read back and not recomputed.

        Returns
        -------
        list of IterationRecord
            The analysed iterations followed by the proposed (not yet simulated) next one.
        """
        if int(n_iterations) != n_iterations or n_iterations < 1:
            raise InputError(f"n_iterations must be a positive integer, got {n_iterations!r}")
        records = self._open_store(store) or self.records

        def save(rec):
            if store is not None:
                write_record(store, rec, self.space)

        if not records:
            records = [start(self.space, self.settings, self.seed)]
            save(records[0])
        for k in range(int(n_iterations)):
            if k == len(records):  # interrupted between analysis and proposal
                records.append(propose(self.space, self.settings, records[k - 1], self.seed))
                save(records[k])
            rec = records[k]
            if rec.analysed:
                continue
            if rec.simulations is None:
                rec.simulations = model(rec.samples)
                save(rec)  # keep expensive simulations even if the analysis fails
            records[k] = analyse(self.space, self.observations, self.settings, rec,
                                 history=records[:k])
            save(records[k])
            records.append(propose(self.space, self.settings, records[k], self.seed))
            save(records[k + 1])
        self.records = records
        return records

    @property
    def analysed(self) -> list[IterationRecord]:
        return [r for r in self.records if r.analysed]

    @property
    def posterior(self):
        """Posterior summary of the last analysed iteration."""
        return self.analysed[-1].posterior
