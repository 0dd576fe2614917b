"""The pipeline's CSV tables (tidy, snake_case headers with units, 12 significant digits, no index column).

The HDF5 files (``calibration.h5``, ``raytrace.h5``, the batch files) hold the same numbers at full
float64 precision; the CSV files are for reading.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..centring import new_pair_scale
from ..config import Case, experiment_laser_energy_J, experiment_radius_m, has_laser

#: 12 significant digits: beyond the precision of any measured, simulated or sampled value, and
#: free of the last-bit noise of unit conversions (19 * 1e-6 * 1e6 uJ is 18.999999999999996, written 19).
FLOAT_FORMAT = "%.12g"

TABLE5_COLUMNS = ["case", "material", "energy_uJ", "parameter", "unit", "mean", "std", "q05",
                  "q50", "q95", "best", "mean_se", "q05_se", "q50_se", "q95_se", "at_bound",
                  "at_posterior", "flags", "series_flags"]


def write_csv(frame: pd.DataFrame, path) -> Path:
    """Write ``frame`` without index, floats with 12 significant digits (:data:`FLOAT_FORMAT`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(path, index=False, float_format=FLOAT_FORMAT)
    return path


def read_csv(path) -> pd.DataFrame:
    """Read a table written by :func:`write_csv` (floats to 12 significant digits)."""
    return pd.read_csv(path)


def _experiment_energies_uJ(case: Case) -> dict:
    return ({e.name: experiment_laser_energy_J(case, e) * 1e6 for e in case.experiments}
            or {None: experiment_laser_energy_J(case, None) * 1e6})


#: the derived quantity Table 5 reports beside the parameters (``energy.csv`` of each case)
ABSORBED_ROW = "absorbed_over_irradiated"


def table5_rows(case: Case, posterior: pd.DataFrame, absorbed: pd.DataFrame | None = None,
                rmse: pd.DataFrame | None = None) -> pd.DataFrame:
    """Table-5 rows of one case from its ``posterior_summary.csv`` frame.

    ``energy_uJ`` is the laser energy of the experiments a parameter applies to; in a joint case a
    parameter shared by experiments of different energies gets NaN (written as an empty field).
    ``absorbed`` (the case's ``energy.csv``) adds one :data:`ABSORBED_ROW` row per experiment: the
    absorbed laser energy over E_in (unit ``-``), posterior statistics over its draws. ``flags``
    (per row): ``at_bound`` and the physical-plausibility flags; ``series_flags`` (the case's, on
    every row): each series that fails a posterior-predictive check of its ``rmse.csv``, as
    ``series: flag,flag`` separated by ``; `` (empty: every series passed).
    """
    energies = _experiment_energies_uJ(case)
    applies = {p.name: p.experiments or list(energies) for p in case.parameters}

    def energy(name):
        values = {energies[e] for e in applies.get(name, list(energies)) if e in energies}
        return values.pop() if len(values) == 1 else np.nan

    out = posterior[[c for c in TABLE5_COLUMNS if c in posterior.columns]].copy()
    out.insert(0, "energy_uJ", [energy(n) for n in out["parameter"]])
    out.insert(0, "material", case.material["name"])
    out.insert(0, "case", case.name)
    if absorbed is not None and len(absorbed):
        derived = absorbed[["energy_uJ", "mean", "std", "q05", "q50", "q95", "best"]].copy()
        derived.insert(0, "unit", "-")
        derived.insert(0, "parameter", ABSORBED_ROW)
        derived.insert(0, "material", case.material["name"])
        derived.insert(0, "case", case.name)
        derived["at_bound"] = False
        if "at_posterior" in out:
            derived["at_posterior"] = out["at_posterior"].iloc[0]
        out = pd.concat([out, derived], ignore_index=True)
    out["flags"] = _flags(case, out)
    failed = []
    if rmse is not None and "flags" in rmse:  # an empty flag field reads back as NaN
        failed = [r for r in rmse.itertuples() if isinstance(r.flags, str) and r.flags]
    out["series_flags"] = "; ".join(f"{r.series}: {r.flags.replace(';', ',')}" for r in failed)
    return out[[c for c in TABLE5_COLUMNS if c in out.columns]]


def _flags(case: Case, rows: pd.DataFrame) -> list:
    """Each row's flags, ``;``-separated: ``at_bound`` and the physical-plausibility flags of
    :func:`sintercal.plausibility.parameter_flags` (radius and chamber temperature of the case)."""
    from sintercal.plausibility import parameter_flags

    model = {p.name: p.model for p in case.parameters}
    model[ABSORBED_ROW] = ABSORBED_ROW
    radius = experiment_radius_m(case, None)
    temperature = float(case.scene.chamber_temperature_C) + 273.15
    out = []
    for row in rows.itertuples():
        flags = ["at_bound"] if bool(getattr(row, "at_bound", False)) else []
        flags += parameter_flags(model.get(row.parameter), float(row.q50), radius_m=radius,
                                 temperature_K=temperature)
        out.append(";".join(flags))
    return out


#: columns of parameters_vs_energy.csv
ENERGY_COLUMNS = ["material", "case", "kind", "parameter", "unit", "energy_uJ", "q05", "q50", "q95"]
#: a new pair's 90 % range from a population: the shared median times exp(+-1.645 tau)
Z90 = 1.6448536269514722


def parameters_vs_energy(table5: pd.DataFrame, cases: dict | None = None) -> pd.DataFrame:
    """Each parameter's posterior against the laser energy (the paper's Fig. 16 as a table).

    ``kind``: ``per_energy`` (a parameter of one experiment: its energy), ``shared`` (one value
    for a joint case's energies: ``energy_uJ`` empty) and ``population`` (a pooled case's shared
    parameter at its median, times exp(+-1.645 tau) -- plus or minus 1.645 tau on a linear scale;
    tau sqrt(1 + 1/n) for centred effects -- at the spread's median: a new pair's 90 % range at
    the medians and, with a trend, at the reference covariate, in ``q05, q95``). A population's
    spread, trend and effects are not listed (they are offsets, in ``table5.csv``). Rows of
    ``absorbed_over_irradiated`` are kept.

    ``cases`` (``{name: loaded case}``, optional): hold-out cases are left out (their posterior
    is one experiment short), cases without a laser too, and a parameter of one experiment of a
    joint case (``fluidity_e19``) is listed under the model parameter it sets (``fluidity``).
    """
    rows = []
    for case, g in table5.groupby("case", sort=False):
        loaded = (cases or {}).get(case)
        if loaded is not None and (loaded.holdout_experiment or not has_laser(loaded)):
            continue
        model = {p.name: p.model or p.name for p in loaded.parameters} if loaded else {}
        names = set(g["parameter"])
        spreads = {n[:-len("_spread")] for n in names if n.endswith("_spread")}
        for row in g.itertuples():
            name = row.parameter
            if (name.endswith(("_spread", "_slope")) or any(name.startswith(f"{s}_effect_") for s in spreads)
                    or row.energy_uJ == 0):
                continue
            kind = "shared" if not np.isfinite(row.energy_uJ) else "per_energy"
            rows.append({"material": row.material, "case": case, "kind": kind,
                         "parameter": model.get(name, name), "unit": row.unit, "energy_uJ": row.energy_uJ,
                         "q05": row.q05, "q50": row.q50, "q95": row.q95})
            if name in spreads:
                tau = float(g.loc[g["parameter"] == f"{name}_spread", "q50"].iloc[0])
                if loaded is not None:
                    tau *= new_pair_scale(len(loaded.population.effects), bool(loaded.population.centred))
                log = loaded is None or loaded.population.scale == "log"
                low, high = ((row.q50 * np.exp(-Z90 * tau), row.q50 * np.exp(Z90 * tau)) if log
                             else (row.q50 - Z90 * tau, row.q50 + Z90 * tau))
                rows.append({**rows[-1], "kind": "population", "q05": low, "q95": high})
    return pd.DataFrame(rows, columns=ENERGY_COLUMNS)
