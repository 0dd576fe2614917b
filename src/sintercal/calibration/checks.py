"""Posterior-predictive checks per measured series: tests a posterior can fail.

A posterior is conditional on its noise model. These checks ask whether the residuals of the
posterior-median prediction look like that noise model (Gelman et al., *Bayesian Data Analysis*,
ch. 6), series by series:

``autocorrelated``
    The lag-1 autocorrelation of the series' innovations (its residuals, decorrelated by its own
    AR(1) model where it has one) lies outside +-2/sqrt(n): the misfit has a shape, which the noise
    model counts as n independent points. The innovations are not centred, so a constant offset
    counts as correlation.
``few_runs`` / ``many_runs``
    The Wald-Wolfowitz runs test of the innovations' signs, |z| > 2: long stretches of one sign
    (a systematic misfit) or alternation.
``band_undercovers``
    Fewer measured points inside the 90 % band of a new measurement than a binomial 1 % tail
    allows for n points at 0.9.
``sigma_inflated``
    The learned noise sigma (posterior median) exceeds :data:`SIGMA_INFLATION` times its prior
    scale: the noise has grown to absorb a misfit (data shifted by +0.3 in a/R are otherwise
    "covered" by a band that the inflated sigma widens).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import binom

#: a learned sigma above this multiple of its prior scale is flagged
SIGMA_INFLATION = 3.0
#: |z| of the runs test and the multiple of 1/sqrt(n) of the lag-1 band
Z_LIMIT = 2.0
#: binomial tail below which the share inside the 90 % band of a measurement is flagged
BAND_TAIL = 0.01

CHECK_COLUMNS = ["series", "lag1_innovation", "lag1_limit", "runs", "runs_expected", "runs_z",
                 "sigma_q05", "sigma_q50", "sigma_q95", "sigma_prior_scale", "inside_90_limit",
                 "flags"]


def lag1_autocorrelation(e) -> float:
    """``sum e_i e_{i+1} / sum e_i^2`` of a sequence (not centred); NaN for fewer than 3 points
    or all zeros."""
    e = np.asarray(e, dtype=float)
    ss = float(e @ e)
    if e.size < 3 or ss == 0.0:
        return float("nan")
    return float(e[1:] @ e[:-1]) / ss


def runs_test(e) -> tuple:
    """``(runs, expected, z)`` of the Wald-Wolfowitz runs test on the signs of ``e`` (zeros
    dropped); z is NaN when one sign is missing."""
    s = np.sign(np.asarray(e, dtype=float))
    s = s[s != 0]
    pos, neg = int(np.sum(s > 0)), int(np.sum(s < 0))
    n = pos + neg
    runs = int(1 + np.sum(s[1:] != s[:-1])) if n else 0
    if pos == 0 or neg == 0:
        return runs, float("nan"), float("nan")
    mu = 2.0 * pos * neg / n + 1.0
    var = (mu - 1.0) * (mu - 2.0) / (n - 1.0)
    return runs, mu, float((runs - mu) / np.sqrt(var)) if var > 0 else float("nan")


def band_limit(n: int, coverage: float = 0.9) -> float:
    """Smallest share of n points inside a ``coverage`` band not flagged (binomial
    :data:`BAND_TAIL` quantile)."""
    return float(binom.ppf(BAND_TAIL, n, coverage) / n) if n else float("nan")


def series_checks(observations, predictive, sigma_draws: dict) -> pd.DataFrame:
    """The checks of every series (columns :data:`CHECK_COLUMNS`).

    Parameters
    ----------
    observations : Observations
        The calibrated series with their noise models.
    predictive : pandas.DataFrame
        Its predictive table (:func:`sintercal.calibration.predictive_table` columns; the ``data``
        rows' ``experiment`` and ``q50`` give the residuals, ``q05_measured, q95_measured`` the
        band of a new measurement where present).
    sigma_draws : dict
        ``{series: sigma[M]}``: posterior draws of each series' noise sigma [unit of the series].

    Returns
    -------
    pandas.DataFrame
        One row per series (named as in the output files); ``flags`` lists the failed checks,
        separated by ``;`` (empty: passed).
    """
    from .naming import series_name

    data = predictive[predictive["grid"] == "data"] if "grid" in predictive else predictive
    rows = []
    for exp in observations:
        name = series_name(exp.name)  # the output files name a series without its unit
        g = data[data["series"].isin([exp.name, name])]
        if g.empty:
            continue
        r = (g["q50"].to_numpy(float) - g["experiment"].to_numpy(float))
        e = exp.noise.innovations(r, exp.times) if exp.noise is not None else r
        n = e.size
        lag1, limit = lag1_autocorrelation(e), Z_LIMIT / np.sqrt(n)
        runs, expected, z = runs_test(e)
        sigma = np.asarray(sigma_draws.get(exp.name, [np.nan]), dtype=float)
        q05, q50, q95 = (np.quantile(sigma, [0.05, 0.5, 0.95]) if np.isfinite(sigma).any()
                         else (np.nan,) * 3)
        scale = (exp.noise.sigma if exp.noise.kind == "fixed" else exp.noise.scale) if exp.noise else np.nan
        flags = []
        if abs(lag1) > limit:
            flags.append("autocorrelated")
        if z < -Z_LIMIT:
            flags.append("few_runs")
        elif z > Z_LIMIT:
            flags.append("many_runs")
        inside_limit = band_limit(n)
        if "q05_measured" in g and g["q05_measured"].notna().all():
            y = g["experiment"].to_numpy(float)
            share = np.mean((y >= g["q05_measured"].to_numpy(float)) & (y <= g["q95_measured"].to_numpy(float)))
            if share < inside_limit:
                flags.append("band_undercovers")
        if exp.noise is not None and exp.noise.kind != "fixed" and q50 > SIGMA_INFLATION * scale:
            flags.append("sigma_inflated")
        rows.append({"series": name, "lag1_innovation": lag1, "lag1_limit": limit, "runs": runs,
                     "runs_expected": expected, "runs_z": z, "sigma_q05": q05, "sigma_q50": q50,
                     "sigma_q95": q95, "sigma_prior_scale": scale, "inside_90_limit": inside_limit,
                     "flags": ";".join(flags)})
    return pd.DataFrame(rows, columns=CHECK_COLUMNS)
