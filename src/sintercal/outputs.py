"""A case's outputs built once: :func:`case_results` computes every table from the filter's store
and writes nothing; :func:`write_case_tables` hands each table to its writer (:mod:`sintercal.io`).

The figures are drawn from the written files by the workflow's plot rules
(:mod:`sintercal.report`), so nothing here imports matplotlib and a figure that fails loses no
table. Units: SI inside; ``predictive.csv`` and ``rmse.csv`` report temperatures like the data
files (degC; an RMSE in K).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from .config import Case

log = logging.getLogger("sintercal.outputs")

#: the tables of :class:`CaseResults` (keys of ``tables``; the workflow's output names)
TABLES = ("iterations", "posterior", "samples", "energy", "predictive", "correlation", "rmse",
          "evidence")


@dataclass
class CaseResults:
    """What a case's outputs hold, computed from its store (nothing written).

    Attributes
    ----------
    case : Case
        The loaded case.
    space, observations, settings
        Its parameter space, calibrated series and filter settings.
    records : list of IterationRecord
        The analysed iterations.
    pool : dict
        :func:`sintercal.calibration.pooled` of ``records``.
    tables : dict
        ``{name: DataFrame}`` for each of :data:`TABLES`.
    absorption : path or tuple
        The absorption table the engine used: the ``absorption_fit.h5`` the workflow's
        absorption rule wrote (a case that takes the traced absorption), else ``(table, source)``
        (:func:`sintercal.io.absorption.constant_absorption`: its constants, or zeros).
    record_files : dict
        ``{iteration: store file}`` the records were read from (``calibration.h5`` copies them).
    """

    case: Case
    space: object
    observations: object
    settings: object
    records: list
    pool: dict
    tables: dict = field(default_factory=dict)
    absorption: object = None
    record_files: dict = field(default_factory=dict)

    @property
    def last(self):
        """The last analysed iteration (the one the tables describe)."""
        return self.records[-1]


def case_results(store, problem, *, model, root_seed: int, raytrace_path, absorption_path,
                 table_points: int, max_iterations: int | None = None) -> CaseResults:
    """Every table of a case's outputs from its filter store.

    Parameters
    ----------
    store : DirectoryStore
        The case's store (its analysed iterations and the engine's per-iteration wall times).
    problem : tuple
        ``(case, space, observations, settings)`` (:func:`sintercal.pipeline.calibrate_case`).
    model : SceneModel
        The case's batch model (:func:`sintercal.scenes.build_model`): the best sample and :data:`~sintercal.predictive.DERIVED_DRAWS`
        posterior draws are rerun once (the store keeps the observables only, not the sintering
        stages or the energy ledger).
    root_seed : int
        The case's root seed (the draws, the band of a new measurement, the checks' sigma draws).
    raytrace_path, absorption_path : path or None
        The material's ``raytrace.h5`` and ``absorption_fit.h5`` (the absorption rule's files);
        None for a scene without a laser pair (its record of the absorption is the zero table).
    table_points : int
        Points of a constant absorption table (a case that does not take the traced one).
    max_iterations : int, optional
        The run's iteration cap: a store that a longer run extended holds more analysed
        iterations than this run made, and the tables are this run's (None: all of them).
    """
    from sintercal.calibration import (correlation_table, evidence_table, iterations_table,
                                       pooled, posterior_table, samples_table)
    from sintercal.calibration.checks import series_checks
    from sintercal.calibration.naming import series_name
    from sintercal.calibration.summary import resample_equal_weights
    from sintercal.config import uses_traced_absorption
    from sintercal.io.absorption import constant_absorption, read_raytrace
    from sintercal.io.batch import read_wall_times_of_store
    from sintercal.predictive import (DERIVED_DRAWS, HOLDOUT_DRAWS, add_measurement_band,
                                      case_predictive_table, case_rmse_table, energy_table,
                                      noise_sums, posterior_runs, regimes_of, sigma_draws)

    case, space, obs, settings = problem
    records = [r for r in store.read() if r.analysed][:max_iterations]
    last, pool = records[-1], pooled(records)
    out = CaseResults(case, space, obs, settings, records, pool,
                      record_files=store.record_files(records))
    r_min = read_raytrace(raytrace_path)["overlap_ratio"].min() if raytrace_path is not None else 0.0
    out.absorption = (absorption_path if uses_traced_absorption(case) else
                      constant_absorption(case, r_min, table_points))
    t = out.tables
    t["iterations"] = iterations_table(records, read_wall_times_of_store(store.path),
                                       posterior_ess=settings.posterior_ess)
    t["posterior"] = posterior_table(space, last)
    t["samples"] = samples_table(space, records)
    runs, row_weights = posterior_runs(model, pool["theta"], pool["weights"], pool["log_likelihood"],
                                       DERIVED_DRAWS, seed=root_seed)
    t["energy"] = energy_table(case, runs, row_weights)
    predictive = case_predictive_table(obs, pool, regimes_of(runs))
    noise = all(exp.noise is not None for exp in obs)
    if noise:
        # the posterior-predictive check: equal-weight draws plus each series' (or group's) sigma
        # as learned at that draw
        w = np.where(np.isfinite(pool["weights"]), pool["weights"], 0.0)
        rng = np.random.default_rng([root_seed, 2])
        draws = resample_equal_weights(w / w.sum(), HOLDOUT_DRAWS, rng)
        add_measurement_band(predictive, obs, pool["curves"], draws, rng, noise_sums(obs, pool["curves"]),
                             return_draws=False)
    predictive["series"] = predictive["series"].map(series_name)  # the unit is in its own column
    t["predictive"] = predictive
    t["correlation"] = correlation_table(space, pool)
    rmse = case_rmse_table(predictive)
    if noise:
        sigma = sigma_draws(obs, pool["curves"], draws, np.random.default_rng([root_seed, 3]))
        rmse = rmse.merge(series_checks(obs, predictive, sigma), on="series", how="left")
    t["rmse"] = rmse
    t["evidence"] = evidence_table(case.name, records, neck_evidence(space, obs, records, last, pool))
    return out


def neck_evidence(space, obs, records, last, pool=None) -> tuple | None:
    """``("neck", log Z, mc_error)``: the evidence of the neck series alone, so that no model
    comparison rests on a temperature curve (the PS files are a reconstruction); the run's own
    evidence where it has no other series; None for the grainlearning likelihood. ``pool``: the
    records' pooled samples (:func:`~sintercal.calibration.pooled`), pooled again if not given."""
    from sintercal.calibration import Observations
    from sintercal.calibration.summary import subset_log_evidence

    if last.log_evidence is None or not np.isfinite(last.log_evidence):
        return None
    necks = [exp for exp in obs if exp.observables[0] == "neck_ratio"]
    if len(necks) == len(obs):
        return ("neck", last.log_evidence, last.log_evidence_se)
    if not necks:
        return None
    return ("neck", *subset_log_evidence(space, records, Observations(necks), pool))


def log_case_results(results: CaseResults) -> None:
    """The log lines of a case's outputs: each series' fit, the series that fail their
    posterior-predictive checks, and a run that stopped before converging."""
    name, last, rmse = results.case.name, results.last, results.tables["rmse"]
    if "flags" in rmse:
        for row in rmse[rmse["flags"] != ""].itertuples():
            log.warning("%s %s fails its posterior-predictive checks: %s (lag-1 innovation "
                        "autocorrelation %.2f against +-%.2f, runs z %.2f, sigma %.3g against a prior "
                        "scale %.3g)", name, row.series, row.flags.replace(";", ", "),
                        row.lag1_innovation, row.lag1_limit, row.runs_z, row.sigma_q50,
                        row.sigma_prior_scale)
    for row in rmse.itertuples():
        log.info("%s %s: RMSE posterior median %.4g %s, best sample %.4g %s; of the points %.0f %% "
                 "inside the parameters' 90 %% band, %s inside a new measurement's", row.series,
                 row.observable, row.rmse_q50, row.unit, row.rmse_best, row.unit, 100 * row.inside_90,
                 f"{100 * row.inside_90_measured:.0f} %" if hasattr(row, "inside_90_measured") else "n/a")
    if not last.converged:
        log.warning("%s: the tables describe iteration %d, not the converged posterior "
                    "(at_posterior=%s, pooled ESS %.0f)", name, last.iteration,
                    last.at_posterior, last.ess_pooled or float("nan"))


def write_case_tables(results: CaseResults, out: dict, *, workflow_config: dict, seed: int,
                      root_seed: int, raytrace_path) -> None:
    """Write a case's tables: ``out`` maps each of :data:`TABLES` to its CSV path, ``h5`` to
    ``calibration.h5`` and ``netcdf`` to ``posterior.nc``."""
    from sintercal.io.netcdf import write_inference_data
    from sintercal.io.results import write_calibration
    from sintercal.io.tables import write_csv

    r = results
    write_calibration(out["h5"], case=r.case, workflow_config=workflow_config, seed=seed,
                      root_seed=root_seed, space=r.space, observations=r.observations,
                      settings=r.settings, records=r.records, pool=r.pool,
                      raytrace_path=raytrace_path, absorption=r.absorption,
                      record_files=r.record_files)
    for name in TABLES:
        write_csv(r.tables[name], out[name])
    write_inference_data(out["netcdf"], r.space, r.observations, r.records, r.pool, seed=root_seed)
    log_case_results(r)
