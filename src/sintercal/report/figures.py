"""The pipeline's figures, each drawn from files the table jobs wrote (what the workflow's plot
rules call): a figure that fails loses no table, and every figure can be redrawn without
rerunning anything."""

from __future__ import annotations

from pathlib import Path

from sintercal.comparison import MISS_QUANTILE_WARN, median_rmse

from .plots import (plot_absorption, plot_corner, plot_iterations, plot_parameters_vs_energy,
                    plot_predictions, plot_predictive, plot_summary)


def _read_csv(path):
    from sintercal.io.tables import read_csv

    return read_csv(path)


def case_figures(case_path, predictive_csv, samples_csv, iterations_csv, calibration_h5,
                 raytrace_csv, out: dict) -> None:
    """A case's four figures: ``out`` maps ``predictive, corner, iterations, absorption`` to
    PNG paths.

    Parameters
    ----------
    case_path : path
        The case file (parameter names, units, boxes and scales label the axes).
    predictive_csv, samples_csv, iterations_csv : path
        The case's ``predictive.csv``, ``samples.csv`` and ``iterations.csv``.
    calibration_h5 : path
        The case's ``calibration.h5``: its ``absorption_fit/table`` is the table the engine used.
    raytrace_csv : path
        The material's traced absorption (``raytrace.csv``).
    """
    from sintercal.calibration import column_name
    from sintercal.config import load_case
    from sintercal.io.results import read_absorption_used

    case = load_case(case_path)
    params = case.parameters
    names = [p.name for p in params]
    log_scale = [p.name for p in params if p.scale == "log"]
    units = {p.name: p.unit for p in params}  # a population's spread: "-"
    plot_predictive(_read_csv(predictive_csv), out["predictive"], title=case.name)
    # samples.csv names parameters with unit suffixes; the plots label them by name and unit
    columns = {column_name(p.name, p.unit): p.name for p in params}
    plot_corner(_read_csv(samples_csv).rename(columns=columns), names, out["corner"],
                weight_column="weight", log_scale=log_scale,
                bounds={p.name: (p.lower, p.upper) for p in params}, units=units)
    plot_iterations(_read_csv(iterations_csv), names, out["iterations"], log_scale=log_scale,
                    units=units)
    plot_absorption(_read_csv(raytrace_csv), read_absorption_used(calibration_h5),
                    out["absorption"], title=case.name)


#: how the hold-out figure's title names each observable's miss, and the unit of its RMSE
_MISS_LABELS = {"neck_ratio": ("neck", ""), "temperature": ("temperature", " K")}


def holdout_title(case: str, table) -> str:
    """The hold-out figure's title: what was predicted and, per observable scored, where its miss
    falls among the misses of its band's own draws (uniform over hold-outs when the bands are
    honest), marked where the band is too narrow for it."""
    title = f"{case}: {table['holdout'].iloc[0]} predicted from the other experiments' posterior"
    lines = []
    for observable, (label, unit) in _MISS_LABELS.items():
        rows = table[(table["observable"] == observable) & (table["grid"] == "data")]
        if "rmse_quantile" not in rows or not rows["rmse_quantile"].notna().any():
            continue
        q = float(rows["rmse_quantile"].iloc[0])
        line = (f"{label} RMSE {median_rmse(table, observable):.3g}{unit}, above {100 * q:.0f} % of "
                "the misses its band allows")
        lines.append(line + (" (band too narrow)" if q > 1.0 - MISS_QUANTILE_WARN else ""))
    return "\n".join([title, *lines])


def holdout_figure(case: str, holdout_csv, path) -> Path:
    """A hold-out case's left-out experiment against its prediction (``holdout.csv``)."""
    table = _read_csv(holdout_csv)
    return plot_predictive(table, path, title=holdout_title(case, table))


def predictions_figure(case: str, predictions_csv, path) -> Path:
    """A case's pairs never measured, predicted (``predictions.csv``)."""
    return plot_predictions(_read_csv(predictions_csv), path,
                            title=f"{case}: pairs never measured, predicted")


def summary_figures(cases, posterior_csvs, predictive_csvs, energy_csv, summary_png,
                    energy_png) -> None:
    """The one page across cases (``summary.png``) and every parameter against E_in
    (``parameters_vs_energy.png``), from each case's ``posterior_summary.csv`` and
    ``predictive.csv`` and the run's ``parameters_vs_energy.csv``."""
    energy = _read_csv(energy_csv)
    energy["unit"] = energy["unit"].fillna("")  # an empty field is read as NaN
    plot_parameters_vs_energy(energy, energy_png)
    plot_summary({c: _read_csv(p) for c, p in zip(cases, posterior_csvs)},
                 {c: _read_csv(p) for c, p in zip(cases, predictive_csvs)}, summary_png)
