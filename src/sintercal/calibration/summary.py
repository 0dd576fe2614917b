"""Tables of a run, computed once from its iteration records (pandas, CSV-ready).

Headers are snake_case; columns carry their unit where they have one. Everything here works on
any batch model: the observables are the experiments' own (names, values, units in the series).
Write with :func:`sintercal.io.tables.write_csv`.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from .likelihood import interpolate_curves
from .posterior import weighted_quantiles


def column_name(name: str, unit: str = "") -> str:
    """``name`` plus a snake_case unit suffix, e.g. ``("C1", "1/(Pa*s)") -> "c1_1_per_pa_s"``."""
    u = unit.replace("/", " per ").replace("*", " ").replace("^", "")
    u = re.sub(r"[^0-9a-zA-Z]+", "_", u).strip("_").lower()
    base = re.sub(r"[^0-9a-zA-Z]+", "_", name).strip("_").lower()
    return f"{base}_{u}" if u else base


def analysed(records) -> list:
    done = [r for r in records if r.analysed]
    if not done:
        raise ValueError("no analysed iteration")
    return done


def pooled(records) -> dict:
    """The pooled samples of all analysed iterations under the last one's weights.

    Returns
    -------
    dict
        ``theta [M, p]``, ``weights [M]`` (normalised; the filter's own), ``log_likelihood [M]``
        (untempered for ``bayesian``, at sigma for ``grainlearning``), ``best_index`` (largest
        prior x likelihood), ``curves`` (``{series: (times, curves[M, d, T])}``).
    """
    done = analysed(records)
    theta = np.concatenate([r.samples for r in done])
    ll = np.concatenate([r.log_likelihood for r in done])
    curves = {name: (done[0].simulations[name][0],
                     np.concatenate([r.simulations[name][1] for r in done]))
              for name in done[0].simulations}
    return {"theta": theta, "weights": np.asarray(done[-1].weights, dtype=float),
            "log_likelihood": ll, "best_index": int(np.argmax(np.where(np.isfinite(ll), ll,
                                                                        -np.inf))),
            "curves": curves}


def predictive_table(observations, pool, units=None) -> pd.DataFrame:
    """Posterior-predictive 5/50/95 % quantiles and the best sample of every series, at the
    series' own times and on the model's output grid.

    Columns: ``series``, ``observable``, ``grid``, ``time_s``, ``experiment``, ``best``, ``q05``,
    ``q50``, ``q95``, ``unit`` (``units[observable]``, default ``"-"``), in the observations'
    units. ``grid == "data"`` rows are at the measured times (the simulation interpolated there,
    as in the likelihood); ``"model"`` rows at the simulation's own times up to the last measured
    one (what figures draw), with ``experiment`` empty. Failed samples (weight 0) are ignored.
    """
    w = pool["weights"]
    frames = []
    for exp in observations:
        times, curves = pool["curves"][exp.name]
        times = np.asarray(times, dtype=float)
        on_model = times <= exp.times[-1] * (1 + 1e-12)
        grids = (("data", exp.times, interpolate_curves(times, curves, exp.times)),
                 ("model", times[on_model], np.asarray(curves, dtype=float)[:, :, on_model]))
        for j, obs in enumerate(exp.observables):
            for grid, at, x in grids:
                xj = x[:, j, :]
                ok = np.all(np.isfinite(xj), axis=1) & (w > 0)
                q = np.array([weighted_quantiles(xj[ok, t], w[ok], [0.05, 0.5, 0.95])
                              for t in range(len(at))])
                frames.append(pd.DataFrame({
                    "series": exp.name, "observable": obs, "grid": grid, "time_s": at,
                    "experiment": exp.values[j] if grid == "data" else np.nan,
                    "best": xj[pool["best_index"]], "q05": q[:, 0], "q50": q[:, 1],
                    "q95": q[:, 2], "unit": (units or {}).get(obs, "-")}))
    return pd.concat(frames, ignore_index=True)


def rmse_table(predictive: pd.DataFrame) -> pd.DataFrame:
    """RMSE of the posterior median and of the best sample per series (its ``data`` rows), and
    the share of measured points inside the 90 % band of the parameters (``inside_90``) and,
    where the table has ``q05_measured, q95_measured``, inside that of a new measurement
    (``inside_90_measured``: the posterior-predictive check)."""
    rows = []
    data = predictive[predictive["grid"] == "data"] if "grid" in predictive else predictive
    measured = "q05_measured" in data and data["q05_measured"].notna().any()
    for series, g in data.groupby("series", sort=True):
        row = {"series": series, "observable": g["observable"].iloc[0], "unit": g["unit"].iloc[0],
               "rmse_q50": float(np.sqrt(np.mean((g["q50"] - g["experiment"]) ** 2))),
               "rmse_best": float(np.sqrt(np.mean((g["best"] - g["experiment"]) ** 2))),
               "inside_90": float(np.mean((g["experiment"] >= g["q05"]) & (g["experiment"] <= g["q95"])))}
        if measured:
            row["inside_90_measured"] = float(np.mean((g["experiment"] >= g["q05_measured"])
                                                      & (g["experiment"] <= g["q95_measured"])))
        row["n_points"] = len(g)
        rows.append(row)
    return pd.DataFrame(rows)


def iterations_table(records, wall_times=None, posterior_ess=None) -> pd.DataFrame:
    """One row per analysed iteration: beta (or sigma), ESS, evidence, components, convergence.

    ``ess_per_iteration_n`` is the ESS of the pooled weights at the iteration's beta over the
    samples per iteration N (what the tempering step holds at ``ess_target``; above 1 once several
    iterations pool), ``ess_pooled`` the same ESS in samples. ``wall_times``: optional
    ``{iteration: simulation wall time [s]}``; ``posterior_ess`` (the stopping rule's pooled ESS,
    in samples) adds a column of that name.
    """
    rows = []
    for r in analysed(records):
        post = r.posterior
        rows.append({
            "iteration": r.iteration, "n_samples": r.n_samples,
            "n_failed": int(np.sum(~np.isfinite(r.chi2))),
            "beta": r.beta, "sigma": r.sigma, "ess_per_iteration_n": r.ess,
            "ess_target": r.ess_target, "ess_pooled": r.ess_pooled,
            **({} if posterior_ess is None else {"posterior_ess": float(posterior_ess)}),
            "at_posterior": r.at_posterior,
            "log_evidence": r.log_evidence, "log_evidence_se": r.log_evidence_se,
            "n_components": r.n_components, "converged": bool(r.converged),
            "root_seed": r.root_seed, "random_state": r.random_state,
            "wall_time_s": float((wall_times or {}).get(r.iteration, np.nan)),
            **{f"q50_{n}": float(post.q50[j]) for j, n in enumerate(post.names)},
            **{f"q05_{n}": float(post.q05[j]) for j, n in enumerate(post.names)},
            **{f"q95_{n}": float(post.q95[j]) for j, n in enumerate(post.names)}})
    return pd.DataFrame(rows)


def posterior_table(space, record) -> pd.DataFrame:
    """One row per parameter: moments, quantiles, best sample, their Monte-Carlo errors, whether
    the mass piles against a bound, and whether the record is the posterior (beta = 1)."""
    post = record.posterior
    return pd.DataFrame({
        "parameter": list(space.names), "unit": list(space.units), "scale": list(space.scales),
        "lower": space.lower, "upper": space.upper,
        "mean": post.mean, "std": post.std, "q05": post.q05, "q50": post.q50, "q95": post.q95,
        "best": post.best, "mean_se": post.mean_se, "q05_se": post.q05_se,
        "q50_se": post.q50_se, "q95_se": post.q95_se,
        "at_bound": [n in post.at_bound for n in space.names],
        "ess": post.ess * post.n_total, "n_total": post.n_total,
        "beta": record.beta, "at_posterior": record.at_posterior,
        "converged": bool(record.converged)})


def samples_table(space, records) -> pd.DataFrame:
    """Every evaluated sample: iteration, index, parameters (unit-suffixed names), its
    log-likelihood, failure flag and weight in the final pooled posterior."""
    done = analysed(records)
    theta = np.concatenate([r.samples for r in done])
    frame = {"iteration": np.concatenate([np.full(r.n_samples, r.iteration) for r in done]),
             "sample": np.concatenate([np.arange(r.n_samples) for r in done])}
    for j, (name, unit) in enumerate(zip(space.names, space.units)):
        frame[column_name(name, unit)] = theta[:, j]
    ll = np.concatenate([r.log_likelihood for r in done])
    frame["log_likelihood"] = ll
    frame["failed"] = ~np.isfinite(np.concatenate([r.chi2 for r in done]))
    frame["weight"] = done[-1].weights
    return pd.DataFrame(frame)


def correlation_table(space, pool) -> pd.DataFrame:
    """Weighted posterior correlations of the parameters (one row per pair).

    Log-scale parameters are correlated in ``log(theta)``, linear ones in ``theta`` -- the
    coordinates in which the prior is uniform. ``|correlation|`` near 1 flags parameters the data
    constrain only in combination.
    """
    theta = np.asarray(pool["theta"], dtype=float)
    x = theta.copy()
    log = np.asarray(space.scales) == "log"
    x[:, log] = np.log(theta[:, log])  # only there: a linear column may be negative (an effect)
    w = np.asarray(pool["weights"], dtype=float)
    ok = np.all(np.isfinite(x), axis=1) & (w > 0)
    x, w = x[ok], w[ok] / w[ok].sum()
    dev = x - w @ x
    cov = (w[:, None] * dev).T @ dev
    sd = np.sqrt(np.diag(cov))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(sd, sd)
    return pd.DataFrame([
        {"parameter_1": a, "parameter_2": b, "correlation": float(corr[i, j]),
         "coordinates": ("log" if space.scales[i] == "log" else "linear") + "/"
         + ("log" if space.scales[j] == "log" else "linear")}
        for i, a in enumerate(space.names) for j, b in enumerate(space.names) if j > i])


def evidence_table(name, records, subset: tuple | None = None) -> pd.DataFrame:
    """``name, log_evidence, mc_error, n_simulations, at_posterior, converged`` of the last
    analysed iteration (the evidence is that of the posterior only once beta = 1), and with
    ``subset = (label, log Z, mc_error)`` (:func:`subset_log_evidence`) the columns
    ``log_evidence_<label>, mc_error_<label>``."""
    done = analysed(records)
    last = done[-1]
    row = {"case": name, "log_evidence": last.log_evidence, "mc_error": last.log_evidence_se,
           "n_simulations": int(sum(r.n_samples for r in done)),
           "at_posterior": last.at_posterior, "converged": bool(last.converged)}
    if subset is not None:
        label, value, error = subset
        row[f"log_evidence_{label}"], row[f"mc_error_{label}"] = float(value), float(error)
    return pd.DataFrame([row])


def subset_log_evidence(space, records, observations, pool: dict | None = None) -> tuple:
    """``(log Z, mc_error)`` of a subset of the calibrated series alone (e.g. the necks without
    the temperatures), from the run's pooled samples: importance sampling under the pooled
    deterministic-mixture proposal, ``log Z_sub = logsumexp(log prior - log q_mix + log L_sub) -
    log N_tot``. The proposals were fitted to the full posterior, which is narrower than the
    subset's; the uniform initial design bounds the weights under a box prior. The stated error is
    the larger of the delta method and the spread between the iterations at beta = 1, as for the
    full evidence (:mod:`sintercal.calibration.tempering`). ``pool``: :func:`pooled` of the
    analysed ``records`` where the caller has it (a long run's curves take gigabytes to pool)."""
    from .likelihood import compute_log_likelihood
    from .posterior import log_mixture_density
    from .tempering import batch_error, iteration_log_evidence, log_evidence

    done = analysed(records)
    pool = pooled(done) if pool is None else pool
    log_base = (space.log_prior(pool["theta"])
                - log_mixture_density(space, [r.samples for r in done], [r.proposal for r in done]))
    ll = compute_log_likelihood(observations, pool["curves"], len(pool["theta"]))
    ev = log_evidence(ll, log_base)
    # as the full evidence's: at least the spread between the iterations at beta = 1
    between = batch_error([iteration_log_evidence(space.log_prior(r.samples), r.log_proposal,
                                                  compute_log_likelihood(observations, r.simulations,
                                                                         r.n_samples))
                           for r in done if r.beta == 1.0])
    return ev.log_evidence, float(np.nanmax([ev.mc_error, between]))


def resample_equal_weights(weights, n, rng) -> np.ndarray:
    """Indices of ``n`` equal-weight draws (systematic resampling) from normalised ``weights``."""
    w = np.asarray(weights, dtype=float)
    positions = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(np.cumsum(w), positions), w.size - 1)
