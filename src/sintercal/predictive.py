"""Prediction from a calibrated posterior: the model rerun at posterior draws, its bands in the
data files' units, and the pairs a case did not calibrate on (a hold-out, the pairs to predict).

It runs the case's batch model (:func:`sintercal.scenes.build_model`: the engine for a pair), so
it sits beside :mod:`sintercal.problem`, above :mod:`sintercal.calibration` (which knows nothing
of sintering). Units: SI inside; the tables report each observable in its data files' unit, as
its scene declares (:attr:`sintercal.scenes.Observable.report`: temperatures in degC), and laser
energies in uJ.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from sintercal.comparison import MISS_QUANTILE_WARN
from sintercal.config import Case, experiment_laser_energy_J, experiment_radius_m
from sintercal.config.case import covariate_extrapolated, covariate_value
from sintercal.config.case_types import FrozenMap
from sintercal.problem import observations_from_case, to_simulations
from sintercal.scenes import SCENE_KINDS, build_model, scene_kind

log = logging.getLogger(__name__)

def report_units(name: str) -> tuple:
    """``(name, unit, offset)`` in the data files' units of the likelihood observable ``name``
    (e.g. ``temperature_K`` -> ``("temperature", "degC", -273.15)``), as its scene kind declares."""
    for kind in SCENE_KINDS.values():
        for observable in kind.observables.values():
            if observable.name == name:
                return observable.report or (name, observable.unit, 0.0)
    raise KeyError(f"no scene kind declares the observable {name!r}")


#: equal-weight posterior draws a case's derived outputs simulate (absorbed energy fraction)
DERIVED_DRAWS = 32


def posterior_runs(model, theta, weights, log_likelihood, n_draws: int, seed: int = 0,
                   new_pair: str | None = None):
    """The engine's full output for the pooled best sample and equal-weight posterior draws.

    Parameters
    ----------
    model : SceneModel
        The case's batch model (:func:`sintercal.scenes.build_model`).
    theta, weights, log_likelihood : ndarray
        The pooled samples ``[N, p]``, their posterior weights and log-likelihoods.
    n_draws : int
        Systematic-resampling draws; each distinct sample is simulated once.
    seed : int
        Seed of the resampling.
    new_pair : str, optional
        A case with a ``population``: the experiment of ``model`` that is a pair not calibrated
        (a hold-out). Every draw then gets its own new effect from the population, u ~ N(0, tau^2)
        with tau of that draw (centred effects: N(0, tau^2 (1 + 1/n)) about the n calibrated
        pairs' mean; about their own line with a trend, N(0, tau^2 (1 + 1/n + x^2 / sum x_i^2))
        at the new pair's relative covariate x; the best sample: u = 0, the population's typical
        pair), so repeated draws are simulated once each, as their effects differ.

    Returns
    -------
    runs : dict
        :func:`simulate_samples` output; row 0 is the best sample (largest log-likelihood), rows
        1.. the distinct draws (with ``new_pair`` or a population: every draw).
    weights : ndarray
        Row weights: 0 for the best sample, each draw's multiplicity for the others.
    """
    from sintercal.calibration.summary import resample_equal_weights

    theta = np.asarray(theta, dtype=float)
    w = np.where(np.isfinite(weights), np.asarray(weights, dtype=float), 0.0)
    draws = resample_equal_weights(w / w.sum(), n_draws, np.random.default_rng(seed))
    ll = np.where(np.isfinite(log_likelihood), log_likelihood, -np.inf)
    best = int(np.argmax(ll))
    pop = model.case.population
    if pop is None:
        unique, counts = np.unique(draws, return_counts=True)
        rows = np.r_[best, unique]
        return model.runs(theta[rows]), np.r_[0.0, counts.astype(float)]
    # one row per draw, so that the calibrated and the new pair's runs share their rows
    rows = np.r_[best, np.sort(draws)]
    theta = theta[rows]
    if new_pair is not None:
        from sintercal.calibration.population import PopulationPrior

        names = [p.name for p in model.case.parameters]
        calibrated = tuple(e for exp, e in pop.effects.items() if exp != new_pair)
        trend = {}
        if pop.derived_trend:  # about the pairs' own line: the spread grows with the distance in x
            trend = {"derived_trend": pop.derived_trend,
                     "covariate": [pop.covariate_values[exp] for exp in pop.effects if exp != new_pair]}
        prior = PopulationPrior(pop.spread_name, calibrated, pop.bound, pop.derived, **trend)
        tau = theta[:, names.index(pop.spread_name)]
        x = pop.covariate_values[new_pair] if pop.derived_trend else 0.0
        u = prior.draw_new(tau, np.random.default_rng([seed, 2]), x)
        u[0] = 0.0
        theta = np.c_[theta, u]
    return model.runs(theta), np.r_[0.0, np.ones(len(rows) - 1)]


def regimes_of(runs) -> dict:
    """``{experiment: (times_s[K], regime[K])}`` of row 0 (the best sample) of
    :func:`posterior_runs`: the REGIME_* codes of :data:`sintercal.engine.layout.REGIME_NAMES`
    (a scene whose runs record no sintering stage has none)."""
    return {name: (run["times_s"], run["regime"][0]) for name, run in runs.items() if "regime" in run}


def energy_table(case: Case, runs, weights):
    """Absorbed laser energy over the irradiated E_in per experiment of a case (the energy factor
    the lumped heat balance needs: laser_gain x the absorbed fractions, averaged over the pulse).

    ``runs, weights`` from :func:`posterior_runs`. Columns: ``dataset, energy_uJ, mean, std, q05,
    q50, q95`` (over the draws), ``best`` (the best sample), ``n_draws``; no rows without a laser.
    """
    import pandas as pd

    from sintercal.calibration.posterior import weighted_quantiles

    rows = []
    for exp in case.experiments:
        energy = experiment_laser_energy_J(case, exp)
        if not energy > 0:
            continue
        value = np.asarray(runs[exp.name]["absorbed_over_irradiated"], dtype=float)
        ok = np.isfinite(value) & (weights > 0)
        x, w = value[ok], weights[ok] / weights[ok].sum()
        mean = float(w @ x)
        q = weighted_quantiles(x, w, [0.05, 0.5, 0.95])
        rows.append({"dataset": exp.name, "energy_uJ": energy * 1e6, "mean": mean,
                     "std": float(np.sqrt(w @ (x - mean) ** 2)), "q05": q[0], "q50": q[1],
                     "q95": q[2], "best": float(value[0]), "n_draws": int(ok.sum())})
    return pd.DataFrame(rows, columns=["dataset", "energy_uJ", "mean", "std", "q05", "q50", "q95",
                                       "best", "n_draws"])


def regime_at(times_s, regime, at_s) -> np.ndarray:
    """The regime names at times ``at_s``: the output row at or just before each (a row's stage
    holds until the next row)."""
    from sintercal.engine.layout import REGIME_NAMES

    times_s = np.asarray(times_s, dtype=float)
    rows = np.clip(np.searchsorted(times_s, np.asarray(at_s, dtype=float) * (1 + 1e-12), side="right") - 1,
                   0, len(times_s) - 1)
    return np.array([REGIME_NAMES[int(c)] for c in np.asarray(regime)[rows]], dtype=object)


def case_predictive_table(observations, pool, regimes: dict | None = None):
    """The posterior-predictive table of :func:`sintercal.calibration.predictive_table` in the
    data files' units (temperatures in degC), with the experiment each series belongs to.

    Columns: ``dataset`` (the case's experiment), ``series``, ``observable``, ``grid``
    (``data``: the measured times; ``model``: the engine's output grid), ``time_s``,
    ``experiment`` (the measured value), ``best``, ``q05``, ``q50``, ``q95``, ``unit`` and, given
    ``regimes`` (:func:`regimes_of`), ``regime``: the best sample's sintering stage at the
    row's time.
    """
    from sintercal.calibration import predictive_table

    table = predictive_table(observations, pool)
    report = {o: report_units(o) for o in table["observable"].unique()}
    name = table["observable"].map(lambda o: report[o][0])
    offset = table["observable"].map(lambda o: report[o][2])
    for col in ("experiment", "best", "q05", "q50", "q95"):
        table[col] = table[col] + offset
    table["unit"] = table["observable"].map(lambda o: report[o][1])
    table["observable"] = name
    table.insert(0, "dataset", table["series"].str.split(".").str[0])
    if regimes is not None:
        table["regime"] = ""
        for dataset, rows in table.groupby("dataset").groups.items():
            if dataset not in regimes:
                continue
            times, codes = regimes[dataset]
            table.loc[rows, "regime"] = regime_at(times, codes, table.loc[rows, "time_s"])
    return table


def case_rmse_table(predictive):
    """:func:`sintercal.calibration.rmse_table` of :func:`case_predictive_table` (a temperature
    RMSE is a difference: in K), with the experiment each series belongs to."""
    from sintercal.calibration import rmse_table

    table = rmse_table(predictive)
    table["unit"] = table["unit"].replace({"degC": "K"})
    table.insert(0, "dataset", table["series"].str.split(".").str[0])
    return table


# ------------------------------------------------------------------------------------ hold-out

def holdout_case(case: Case) -> Case | None:
    """The case as it predicts its held-out experiment (that experiment alone), or None for a case
    without ``holdout``."""
    exp = case.holdout_experiment
    if exp is None:
        return None
    out = replace(case, experiments=(exp,), holdout=None, holdout_experiment=None)
    pop = case.population
    if pop is not None:
        # a new pair: its effect is one more column, drawn from the population per draw
        # (posterior_runs(new_pair=...)); the calibrated pairs' effects do not apply to it
        effect = f"{pop.parameter}_effect_{exp.name}"
        template = next(p for p in case.parameters if p.role == "effect")
        resolved = replace(pop, effects=FrozenMap({**pop.effects, exp.name: effect}))
        if pop.slope_name:  # the trend at this pair's own covariate
            resolved = replace(resolved, covariate_values=FrozenMap(
                {**pop.covariate_values, exp.name: covariate_value(case, exp)}))
        out = replace(out, parameters=(*case.parameters, replace(template, name=effect, experiments=(exp.name,))),
                      population=resolved)
    return out


#: equal-weight posterior draws a hold-out prediction simulates (repeated draws once)
HOLDOUT_DRAWS = 400
#: measurement-noise draws per posterior draw in the band of a new measurement
NOISE_DRAWS = 25


def noise_sums(observations, simulations) -> dict:
    """``{noise_key: (S[N], n, log_det)}``: the (decorrelated) sums of squares of every simulated
    row, the point count and the correlation term of each noise group or ungrouped series
    (``S[N, G]`` and ``log_det[G]`` for a grid of correlation times)
    (:func:`sintercal.calibration.likelihood.grouped_sums`)."""
    from sintercal.calibration.likelihood import grouped_sums, interpolate_curves

    series = [(exp, interpolate_curves(np.asarray(simulations[exp.name][0], float),
                                       np.asarray(simulations[exp.name][1], float), exp.times))
              for exp in observations]
    return {key: (s, n, log_det) for key, (_, s, n, log_det) in grouped_sums(series).items()}


def sigma_draws(observations, simulations, draws, rng) -> dict:
    """``{series: sigma[len(draws)]}``: one draw of each series' noise sigma [unit of the series]
    per equal-weight posterior draw, from its posterior given that row's sums (its noise group's,
    where it shares one; :meth:`~sintercal.calibration.noise.NoiseModel.draw_sigma_given`)."""
    from sintercal.calibration.likelihood import noise_key

    sums = noise_sums(observations, simulations)
    out, by_key = {}, {}
    for exp in observations:
        key = noise_key(exp)
        if key not in by_key:
            s, n, log_det = sums[key]
            s = np.asarray(s, dtype=float)[draws]
            finite = np.all(np.isfinite(s.reshape(len(s), -1)), axis=1)
            by_key[key] = exp.noise.draw_sigma_given(s[finite], n, rng, log_det)
        out[exp.name] = by_key[key]
    return out


def add_measurement_band(table, observations, simulations, draws, rng, learned=None,
                         return_draws: bool = True) -> dict:
    """Columns ``q05_measured, q95_measured`` on the ``data`` rows of a predictive table: the
    5-95 % band of a new measurement, each equal-weight posterior draw plus ``NOISE_DRAWS`` noise
    draws (the marginal per point, which the series' correlation leaves unchanged).

    Returns ``{series: draws[M, T]}``, whole new measurements in the table's units at the series'
    data rows: the same draws with their noise correlated as the series' noise model says (AR(1)
    or Matern-3/2, at each draw's correlation time where the model has a grid), which the spread
    of a whole curve's miss needs (:func:`add_miss_calibration`); independent noise would make
    large misses of a correlated series look rarer than they are.

    Parameters
    ----------
    simulations : dict
        ``{series: (times, curves[N, 1, T])}`` of the simulated rows.
    draws : ndarray[int]
        Row indices of the equal-weight posterior draws (repeats allowed).
    learned : dict, optional
        :func:`noise_sums` of the calibrated series on the same rows. A series whose noise key
        (:func:`sintercal.calibration.likelihood.noise_key`) is there draws sigma from its
        posterior given that row's sums
        (:meth:`~sintercal.calibration.noise.NoiseModel.draw_sigma_given`); any other from its
        noise model before data (:meth:`~sintercal.calibration.noise.NoiseModel.draw_sigma`).
    return_draws : bool
        False: the band columns only, and an empty dict (the draws are not correlated).
    """
    from sintercal.calibration.likelihood import interpolate_curves, noise_key

    table["q05_measured"] = np.nan
    table["q95_measured"] = np.nan
    measurements = {}
    for exp in observations:
        times, curves = simulations[exp.name]
        x = interpolate_curves(np.asarray(times, float), np.asarray(curves, float), exp.times)[draws, 0, :]
        sums = (learned or {}).get(noise_key(exp))
        keep = np.all(np.isfinite(x), axis=1)
        grid = exp.noise.correlation_grid
        if sums is None:
            x = x[keep]
            sigma = exp.noise.draw_sigma(len(x) * NOISE_DRAWS, rng)
            # no data on the correlation time: the grid's uniform prior, from a stream of its own
            # so that the band's draws stay those of the series' noise level alone
            pick = rng.spawn(1)[0].integers(len(grid), size=len(sigma)) if grid else None
        else:
            s = np.asarray(sums[0], dtype=float)[draws]
            keep &= np.all(np.isfinite(s.reshape(len(s), -1)), axis=1)
            x = x[keep]
            s = np.repeat(s[keep], NOISE_DRAWS, axis=0)
            pick = exp.noise.draw_correlation_given(s, sums[1], rng, sums[2]) if s.ndim == 2 else None
            sigma = exp.noise.draw_sigma_given(s, sums[1], rng, sums[2], pick=pick)
        unit_draws = rng.standard_normal((len(sigma), x.shape[1]))
        mean = np.repeat(x, NOISE_DRAWS, axis=0)
        noisy = mean + sigma[:, None] * unit_draws
        q05, q95 = np.quantile(noisy, [0.05, 0.95], axis=0)
        rows = (table["series"] == exp.name) & (table["grid"] == "data")
        offset = report_units(exp.observables[0])[2]
        table.loc[rows, "q05_measured"] = q05 + offset
        table.loc[rows, "q95_measured"] = q95 + offset
        if not return_draws:
            continue
        if exp.noise.correlation != "none":
            noisy = mean + sigma[:, None] * exp.noise.correlated(unit_draws, exp.times, pick)
        measurements[exp.name] = noisy + offset
    return measurements


def bands_too_narrow(table) -> dict:
    """``{series: rmse_quantile}`` of the series of a table with :func:`add_miss_calibration`'s
    columns whose miss exceeds that of more than ``1 - MISS_QUANTILE_WARN`` of their band's own
    draws: a misfit the band does not carry (model error the noise model does not describe)."""
    if "rmse_quantile" not in table:
        return {}
    q = table.groupby("series", sort=False)["rmse_quantile"].first()
    return {str(k): float(v) for k, v in q[q > 1.0 - MISS_QUANTILE_WARN].items()}


def add_miss_calibration(table, measurements: dict) -> None:
    """Columns ``rmse_quantile, rmse_ratio_q05, rmse_ratio_q95`` on every row of each series of
    ``measurements`` (:func:`add_measurement_band`'s draws): where the series' RMSE about its
    median falls among the RMSEs of the band's own draws, and the range of RMSE/band-RMS ratios
    a calibrated prediction gives (:func:`sintercal.comparison.miss_calibration`)."""
    from sintercal.comparison import miss_calibration

    for column in ("rmse_quantile", "rmse_ratio_q05", "rmse_ratio_q95"):
        table[column] = np.nan
    for name, draws in measurements.items():
        series = table["series"] == name
        rows = table[series & (table["grid"] == "data")]
        values = miss_calibration(rows["experiment"].to_numpy(), rows["q50"].to_numpy(), draws,
                                  0.5 * (rows["q95_measured"] - rows["q05_measured"]).to_numpy())
        table.loc[series, ["rmse_quantile", "rmse_ratio_q05", "rmse_ratio_q95"]] = values


def holdout_table(case: Case, theta, weights, log_likelihood, absorption=None,
                  temperature_mode: str = "mean", seed: int = 0, n_draws: int = HOLDOUT_DRAWS):
    """Posterior prediction of a case's held-out experiment.

    Parameters
    ----------
    case : Case
        A loaded case with ``holdout``.
    theta : ndarray[N, p]
        The pooled posterior samples (columns: the case's parameters, SI).
    weights : ndarray[N]
        Their posterior weights.
    log_likelihood : ndarray[N]
        Their log-likelihoods on the calibrated experiments (the best one is drawn as ``best``).
    absorption, temperature_mode
        As :func:`sintercal.scenes.build_model`.
    seed : int
        Seed of the systematic resampling of ``n_draws`` equal-weight draws.

    Returns
    -------
    pandas.DataFrame
        :func:`case_predictive_table` of the held-out experiment (its measured times and the
        model's grid; q05/q50/q95 over the draws: the parameters' uncertainty; ``best`` the
        calibration's best sample) with ``q05_measured, q95_measured`` (the band of a new
        measurement: the draws plus the series' noise, on the data rows; a noise ``group`` the
        calibration shared gives its sigma as learned there), ``energy_uJ`` [uJ],
        ``holdout`` (the experiment's name), ``n_draws`` (distinct samples simulated),
        ``extrapolated`` (:func:`~sintercal.config.case.covariate_extrapolated`) and, per series,
        ``rmse_quantile, rmse_ratio_q05, rmse_ratio_q95`` (:func:`add_miss_calibration`: the
        miss against the misses the band itself allows).
    """
    predict = holdout_case(case)
    if predict is None:
        raise ValueError(f"case {case.name!r} has no holdout")
    model = build_model(predict, absorption, temperature_mode)
    new_pair = predict.experiments[0].name if predict.population else None
    runs, row_weights = posterior_runs(model, theta, weights, log_likelihood, n_draws, seed, new_pair)
    pool = {"weights": row_weights, "best_index": 0, "curves": to_simulations(predict, runs)}
    observations = observations_from_case(predict)
    table = case_predictive_table(observations, pool, regimes_of(runs))
    learned = None
    if any(exp.noise.group is not None for exp in observations):
        # the held-out series' sigma as its group learned it on the calibrated series, draw by draw
        calibrated, _ = posterior_runs(build_model(case, absorption, temperature_mode), theta, weights,
                                       log_likelihood, n_draws, seed)
        learned = noise_sums(observations_from_case(case), to_simulations(case, calibrated))
    draws = np.repeat(np.arange(len(row_weights)), row_weights.astype(int))  # the best has weight 0
    measurements = add_measurement_band(table, observations, pool["curves"], draws,
                                        np.random.default_rng([seed, 1]), learned)
    exp = predict.experiments[0]
    table.insert(1, "energy_uJ", experiment_laser_energy_J(case, exp) * 1e6)
    table["holdout"] = exp.name
    table["n_draws"] = len(row_weights) - 1
    table["extrapolated"] = _extrapolated(case, exp)
    add_miss_calibration(table, measurements)
    return table


def _extrapolated(case: Case, experiment) -> bool:
    """:func:`~sintercal.config.case.covariate_extrapolated`, logged as a warning when true."""
    outside = covariate_extrapolated(case, experiment)
    if outside:
        log.warning("%s: %s lies outside the %s of the calibrated pairs: its prediction extrapolates "
                    "the population's trend, and its band assumes the trend holds there", case.name,
                    experiment.name, case.population.covariate.name)
    return outside


def prediction_table(case: Case, theta, weights, log_likelihood, absorption=None,
                     temperature_mode: str = "mean", seed: int = 0, n_draws: int = HOLDOUT_DRAWS):
    """Posterior prediction of a case's pairs never measured (``predict:``).

    Each predicted pair runs at ``n_draws`` equal-weight posterior draws (a pooled case: each
    draw with a new effect from the population, :func:`posterior_runs` ``new_pair``). Per
    observable the table gives, on the model's output grid, the band of the model (``q05, q50,
    q95``: parameters, and the population's spread) and of a new measurement (``q05_measured,
    q95_measured``: each draw plus noise whose sigma is the one the calibrated series of that
    observable learned at the same draw, its noise group's where it has one), and ``best`` (the
    best sample, u = 0). Temperatures in degC like the data.

    Returns
    -------
    pandas.DataFrame
        ``dataset, energy_uJ, radius_m, observable, time_s, best, q05, q50, q95,
        q05_measured, q95_measured, unit, n_draws, extrapolated`` (the pair lies outside the
        covariate range of the calibrated pairs: :func:`~sintercal.config.case.covariate_extrapolated`).
    """
    import pandas as pd

    from sintercal.calibration.likelihood import noise_key

    rng = np.random.default_rng([seed, 5])
    calibrated_obs = observations_from_case(case)
    calibrated, _ = posterior_runs(build_model(case, absorption, temperature_mode), theta, weights,
                                   log_likelihood, n_draws, seed)
    sums = noise_sums(calibrated_obs, to_simulations(case, calibrated))
    rows = []
    for entry in case.predict:
        predict = holdout_case(replace(case, holdout_experiment=entry))
        new_pair = entry.name if predict.population else None
        runs, w = posterior_runs(build_model(predict, absorption, temperature_mode), theta, weights,
                                 log_likelihood, n_draws, seed, new_pair)
        run = runs[entry.name]
        radius = experiment_radius_m(case, entry)
        extrapolated = _extrapolated(case, entry)
        # every observable the scene declares and this run simulated, in its data files' unit
        observables = {key: o for key, o in scene_kind(predict).observables.items() if o.run_key in run}
        for observable, declared in observables.items():
            x, (_, unit, offset) = run[declared.run_key], report_units(declared.name)
            draws = np.repeat(np.arange(len(w)), w.astype(int))
            x_draws = x[draws]
            keep = np.all(np.isfinite(x_draws), axis=1)
            q = np.quantile(x_draws[keep], [0.05, 0.5, 0.95], axis=0).T  # equal-weight draws
            measured = np.full((x.shape[1], 2), np.nan)
            series = [e for e in calibrated_obs if e.observables[0] == declared.name]
            if series:
                s, n, log_det = sums[noise_key(series[0])]
                s = np.asarray(s, dtype=float)[draws]
                ok = keep & np.all(np.isfinite(s.reshape(len(s), -1)), axis=1)  # a failed calibrated row
                sigma = series[0].noise.draw_sigma_given(np.repeat(s[ok], NOISE_DRAWS, axis=0), n, rng, log_det)
                noisy = np.repeat(x_draws[ok], NOISE_DRAWS, axis=0)
                noisy = noisy + sigma[:, None] * rng.standard_normal(noisy.shape)
                measured = np.quantile(noisy, [0.05, 0.95], axis=0).T
            rows.append(pd.DataFrame({
                "dataset": entry.name, "energy_uJ": experiment_laser_energy_J(case, entry) * 1e6, "radius_m": radius,
                "observable": observable, "time_s": run["times_s"], "best": x[0] + offset,
                "q05": q[:, 0] + offset, "q50": q[:, 1] + offset, "q95": q[:, 2] + offset,
                "q05_measured": measured[:, 0] + offset, "q95_measured": measured[:, 1] + offset,
                "unit": unit, "n_draws": int(keep.sum()),
                "extrapolated": extrapolated}))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
