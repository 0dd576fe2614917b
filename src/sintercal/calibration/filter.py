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
from .posterior import log_mixture_density, summarize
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
            history=()) -> IterationRecord:
    """Weight one simulated iteration, choose sigma and update the posterior.

    All iterations so far are pooled with deterministic-mixture weights
    ``w ∝ prior L_sigma / sum_k (N_k / N_tot) q_k``; sigma is solved so that the ESS of these
    weights, ``1 / (N sum w^2)`` with N the samples per iteration, equals ``ess_target``.

    Parameters
    ----------
    space, observations, settings
    record : IterationRecord
        This iteration's samples and ``log_proposal`` (and optionally its simulations).
    simulations : dict, optional
        ``{experiment: (sim_times[T_sim], curves[N, d, T_sim])}``; default ``record.simulations``.
    history : sequence of IterationRecord
        The analysed previous iterations (their samples, misfits and proposals).

    Returns
    -------
    IterationRecord
        A copy of ``record`` with misfit, sigma, ESS, pooled weights, posterior and
        ``converged`` set.
    """
    _check_samples(space, record)
    sims = record.simulations if simulations is None else simulations
    if sims is None:
        raise InputError(f"iteration {record.iteration} has no simulations to analyse")
    misfit = compute_misfit(observations, sims, record.n_samples, settings.cov_scale,
                            settings.per_step_floor)
    pool = _pooled(record, history)
    chi2 = np.concatenate([h.chi2 for h in pool[:-1]] + [misfit.chi2])
    samples = [h.samples for h in pool]
    theta = np.concatenate(samples)
    log_base = space.log_prior(theta) - log_mixture_density(space, samples,
                                                            [h.proposal for h in pool])
    n = record.n_samples
    if settings.sigma_fixed is not None:  # known noise
        sigma, reachable = settings.sigma_fixed, True
    else:
        sol = solve_sigma(chi2, log_base, settings.ess_target, n_ref=n)
        sigma, reachable = sol.sigma, sol.reachable
    ll = Misfit(chi2, misfit.n_data, misfit.log_det).log_likelihood(sigma)
    log_w = log_base + ll
    w = normalize_log_weights(log_w)
    post = summarize(space, theta, log_w, space.log_prior(theta) + ll,
                     settings.pileup_edge, settings.pileup_mass)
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
        converged=bool(converged))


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
    log.info("iteration %d: N=%d sigma=%.6g ESS=%.4f (target %.4f) components=%d converged=%s",
             record.iteration, record.n_samples, record.sigma, record.ess, record.ess_target,
             _n_fitted(mixture, settings), record.converged)
    return IterationRecord(k, new, log_proposal_density(space, mixture, new), mixture,
                           seed, random_state)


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
                records.append(propose(self.space, self.settings, records[k - 1],
                                       records[:k - 1], self.seed))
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
            records.append(propose(self.space, self.settings, records[k], records[:k],
                                   self.seed))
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
