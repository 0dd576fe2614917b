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
           "holdout_rmse", "holdout_band_rms", "holdout_inside_90", "holdout_inside_90_model",
           "holdout_experiments", "holdout_extrapolated")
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
    half = (rows["q95_measured"] - rows["q05_measured"]) / (2.0 * Z90)
    return float(np.sqrt(np.mean(half ** 2)))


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
    prediction whose band is honest has an RMSE near it), ``holdout_extrapolated`` whether a
    held-out pair lies outside the covariate range of the pairs that calibrated it (its band then
    assumes the population's trend holds beyond its data).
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
            "holdout_inside_90": (inside_90(held, "neck_ratio", ("q05_measured", "q95_measured"))
                                  if held is not None else float("nan")),
            "holdout_inside_90_model": inside_90(held, "neck_ratio") if held is not None else float("nan"),
            "holdout_experiments": (" ".join(sorted(set(held["holdout"]))) if held is not None else ""),
            "holdout_extrapolated": (bool(held["extrapolated"].astype(bool).any())
                                     if held is not None and "extrapolated" in held else False)})
    return pd.DataFrame(rows, columns=list(COLUMNS))
