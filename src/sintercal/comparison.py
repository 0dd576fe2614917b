"""Model comparison across the cases of a run: evidence, fit and hold-out prediction side by side.

One row per case: which contact law it calibrates (``model``), the parameter its pairs shift
(``population``: a pooled case; empty otherwise), how many parameters, its log evidence (the
tempering's estimate, :mod:`sintercal.calibration.tempering`) and that of its neck series alone
(``log_evidence_neck``: no comparison need rest on a temperature curve), and the RMSE of its
posterior median on the neck ratio and temperature of its own experiments, and of its hold-out
predictions. The evidence compares models *on the same data*: only cases with the same
experiments are comparable by it (the README's model-comparison section).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .config import Case

#: model_comparison.csv columns, in order
COLUMNS = ("case", "model", "population", "n_parameters", "n_experiments", "log_evidence", "mc_error",
           "log_evidence_neck", "mc_error_neck", "at_posterior", "neck_rmse", "temperature_rmse_K",
           "holdout_rmse", "holdout_band_rms", "holdout_rmse_quantile", "holdout_quantile_ks_p",
           "holdout_inside_90", "holdout_inside_90_model", "holdout_experiments",
           "holdout_extrapolated")
#: half-width of a 5-95 % normal band in standard deviations
Z90 = 1.6448536269514722


def n_sampled(case) -> int:
    """Calibrated parameters a case samples: a centred population's derived effects are none."""
    pop = case.population
    derived = 0 if pop is None else (pop.derived is not None) + (pop.derived_trend is not None)
    return len(case.parameters) - derived


def band_rms(predictive: pd.DataFrame, observable: str) -> float:
    """The RMS spread a new measurement's 5-95 % band implies over the measured points of
    ``observable``: sqrt(mean(((q95_measured - q05_measured) / (2 z_0.95))^2)) (a normal band); a
    calibrated prediction's RMSE agrees with it. NaN without such a band."""
    rows = predictive[(predictive["grid"] == "data") & (predictive["observable"] == observable)]
    if rows.empty or "q95_measured" not in rows:
        return float("nan")
    return _rms_of_band(0.5 * (rows["q95_measured"] - rows["q05_measured"]).to_numpy())


def _rms_of_band(half_width) -> float:
    """RMS standard deviation of a normal band with 5-95 % half-widths ``half_width[T]``."""
    return float(np.sqrt(np.mean((np.asarray(half_width, dtype=float) / Z90) ** 2)))


def miss_calibration(observed, median, pseudo, half_width) -> tuple[float, float, float]:
    """How a prediction's miss compares with the misses its own band of a new measurement allows.

    A single pair's RMSE about the median is one draw: even for a calibrated prediction it lies
    anywhere in a range set by what dominates the band (a shift common to the whole curve, such as
    a new pair's effect, makes the RMSE/band-RMS ratio as wide as |z| for a standard normal z: 0.06
    to 1.96 at 5-95 %). This gives that range and where the observed miss falls in it.

    Parameters
    ----------
    observed, median : ndarray[T]
        The measured points and the prediction's median at them (one unit).
    pseudo : ndarray[M, T]
        Draws of a new measurement at those points: posterior draws of the curve plus noise (the
        draws the band's quantiles were taken from).
    half_width : ndarray[T]
        Half-widths of the band's 5-95 % interval.

    Returns
    -------
    quantile : float
        Share of the draws whose RMSE about the median is below the observed RMSE (ties count
        half): uniform on (0, 1) for a calibrated prediction; near 1 when the band is too narrow,
        near 0 when it is too wide.
    ratio_q05, ratio_q95 : float
        The 5 % and 95 % quantiles of the draws' RMSE over the band's RMS spread
        (:func:`band_rms`): the ratios a calibrated prediction gives.
    """
    observed, median = np.asarray(observed, dtype=float), np.asarray(median, dtype=float)
    pseudo = np.atleast_2d(np.asarray(pseudo, dtype=float))
    if pseudo.shape[1] != observed.size or median.size != observed.size or not observed.size:
        raise ValueError(f"miss_calibration: {observed.size} observed points, {median.size} medians, "
                         f"draws of {pseudo.shape[1]} points")
    rmse_obs = np.sqrt(np.mean((observed - median) ** 2))
    rmse = np.sqrt(np.mean((pseudo - median) ** 2, axis=1))
    quantile = (np.sum(rmse < rmse_obs) + 0.5 * np.sum(rmse == rmse_obs)) / rmse.size
    spread = _rms_of_band(half_width)
    lo, hi = np.quantile(rmse / spread, [0.05, 0.95]) if spread > 0 else (np.nan, np.nan)
    return float(quantile), float(lo), float(hi)


def rmse_quantile(predictive: pd.DataFrame, observable: str) -> float:
    """The ``rmse_quantile`` of the one held-out series of ``observable`` in a hold-out table
    (:func:`miss_calibration`); NaN without it, or for several held-out series pooled (each has
    its own)."""
    rows = predictive[(predictive["grid"] == "data") & (predictive["observable"] == observable)]
    if rows.empty or "rmse_quantile" not in rows or rows["series"].nunique() != 1:
        return float("nan")
    return float(rows["rmse_quantile"].iloc[0])


#: a series whose miss exceeds that of all but this share of its band's own draws is reported as
#: a band too narrow for its miss (a calibrated band puts this share of hold-outs there)
MISS_QUANTILE_WARN = 0.005

#: fewest held-out series whose rmse_quantile values a uniformity test is run on
FEWEST_FOR_KS = 3


def quantile_uniformity(predictive: pd.DataFrame, observable: str) -> float:
    """Kolmogorov-Smirnov p-value of the ``rmse_quantile`` of every held-out series of
    ``observable`` in a (pooled) hold-out table against the uniform law it follows when the bands
    are honest: small when the misses pile near 1 (bands too narrow) or near 0 (too wide). NaN
    for fewer than ``FEWEST_FOR_KS`` series, on which no test says much."""
    from scipy import stats

    rows = predictive[(predictive["grid"] == "data") & (predictive["observable"] == observable)]
    if rows.empty or "rmse_quantile" not in rows:
        return float("nan")
    q = rows.groupby("series")["rmse_quantile"].first().dropna()
    return float(stats.kstest(q.to_numpy(), "uniform").pvalue) if len(q) >= FEWEST_FOR_KS else float("nan")


def median_rmse(predictive: pd.DataFrame, observable: str) -> float:
    """RMSE of the posterior median over every measured point of ``observable`` (the ``data``
    rows of a predictive or hold-out table; temperatures in the table's degC, a difference in K);
    NaN without such points."""
    rows = predictive[(predictive["grid"] == "data") & (predictive["observable"] == observable)]
    if rows.empty:
        return float("nan")
    return float(np.sqrt(np.mean((rows["q50"] - rows["experiment"]) ** 2)))


def inside_90(predictive: pd.DataFrame, observable: str, band=("q05", "q95")) -> float:
    """Share of the measured points of ``observable`` inside a 5-95 % band (``band``: its two
    columns; the hold-out tables' ``q05_measured, q95_measured`` include measurement noise)."""
    rows = predictive[(predictive["grid"] == "data") & (predictive["observable"] == observable)]
    if rows.empty or not set(band) <= set(rows.columns):
        return float("nan")
    return float(np.mean((rows["experiment"] >= rows[band[0]]) & (rows["experiment"] <= rows[band[1]])))


def extended_case(case: Case) -> str | None:
    """The name of the case a case ``extends`` (its first base file's stem), or None."""
    files = list(case.source_files)
    return Path(files[1]).stem if len(files) > 1 else None


def model_comparison_table(cases: dict, evidence: dict, predictive: dict, holdout: dict) -> pd.DataFrame:
    """The :data:`COLUMNS` table.

    Parameters
    ----------
    cases : dict
        ``{name: loaded case}``.
    evidence, predictive : dict
        ``{name: table}``: each case's ``evidence.csv`` and ``predictive.csv``.
    holdout : dict
        ``{name: holdout.csv table}`` of the hold-out cases of the run.

    A hold-out case's ``holdout_*`` columns describe its own prediction; a case other cases
    extend as hold-outs gets those predictions pooled (every held-out point of its
    leave-one-out variants in the run). Cases without a prediction have NaN there.
    ``holdout_inside_90`` is the share of held-out neck points inside the band of a new
    measurement (posterior draws plus noise), ``holdout_inside_90_model`` inside the parameters'
    band alone, ``holdout_band_rms`` the RMS spread that band implies (:func:`band_rms`: a
    prediction whose band is honest has an RMSE near it on average over pairs),
    ``holdout_rmse_quantile`` where the held-out neck's RMSE falls among the RMSEs of its band's
    own draws (:func:`miss_calibration`; uniform over hold-outs when the bands are honest; NaN for
    a base case's pooled hold-outs), ``holdout_quantile_ks_p`` the uniformity test of those
    quantiles over a base case's pooled hold-outs (:func:`quantile_uniformity`),
    ``holdout_extrapolated`` whether a held-out pair lies outside the covariate range of the pairs
    that calibrated it (its band then assumes the population's trend holds beyond its data).
    """
    predictions = {}  # case -> [hold-out tables that predict one of its experiments]
    for name, table in holdout.items():
        predictions.setdefault(name, []).append(table)
        base = extended_case(cases[name])
        if base in cases:
            predictions.setdefault(base, []).append(table)
    rows = []
    for name, case in cases.items():
        ev = evidence[name].iloc[0]
        held = pd.concat(predictions[name], ignore_index=True) if name in predictions else None
        rows.append({
            "case": name, "model": case.contact.law, "n_parameters": n_sampled(case),
            "n_experiments": len(case.experiments), "log_evidence": float(ev["log_evidence"]),
            "mc_error": float(ev["mc_error"]),
            "log_evidence_neck": float(ev.get("log_evidence_neck", np.nan)),
            "mc_error_neck": float(ev.get("mc_error_neck", np.nan)),
            "population": case.population.parameter if case.population else "",
            "at_posterior": bool(ev["at_posterior"]),
            "neck_rmse": median_rmse(predictive[name], "neck_ratio"),
            "temperature_rmse_K": median_rmse(predictive[name], "temperature"),
            "holdout_rmse": median_rmse(held, "neck_ratio") if held is not None else float("nan"),
            "holdout_band_rms": band_rms(held, "neck_ratio") if held is not None else float("nan"),
            "holdout_rmse_quantile": (rmse_quantile(held, "neck_ratio") if held is not None
                                      else float("nan")),
            "holdout_quantile_ks_p": (quantile_uniformity(held, "neck_ratio") if held is not None
                                      else float("nan")),
            "holdout_inside_90": (inside_90(held, "neck_ratio", ("q05_measured", "q95_measured"))
                                  if held is not None else float("nan")),
            "holdout_inside_90_model": inside_90(held, "neck_ratio") if held is not None else float("nan"),
            "holdout_experiments": (" ".join(sorted(set(held["holdout"]))) if held is not None else ""),
            "holdout_extrapolated": (bool(held["extrapolated"].astype(bool).any())
                                     if held is not None and "extrapolated" in held else False)})
    return pd.DataFrame(rows, columns=list(COLUMNS))
