"""Ray-trace sweep and absorption-fit files, and the table handed to the engine.

* ``raytrace.h5`` / ``raytrace.csv``: the sweep of :func:`sintercal.optics.sweep_absorption`
  (``overlap_ratio`` = r = δ/(2R) [-], absorbed fractions per particle [-], standard error of the
  total, escaped and cut-off fractions, change on doubling the rays, seconds per point).
* ``absorption_fit.h5``: :func:`sintercal.optics.io.write_hdf5` layout (``/curve``, ``/fit``,
  ``/table``); ``absorption_fit.csv``: the uniform ``/table`` the engine interpolates.
"""

from __future__ import annotations

import h5py
import numpy as np
import pandas as pd

from .tables import write_csv

SWEEP_COLUMNS = ("overlap_ratio", "e_abs_particle1", "e_abs_particle2", "std_error", "escaped",
                 "cut_off", "change_on_doubling", "seconds")
SWEEP_UNITS = {"seconds": "s"}


def has_laser(case) -> bool:
    """Whether the case's scene has a laser pulse with non-zero energy."""
    laser = case["scene"].get("laser")
    return bool(laser) and float(laser.get("energy_J", 0.0)) > 0


def trace_settings(case: dict, raytrace_cfg: dict) -> dict:
    """Rays and method: the workflow config's values, else the case's ``absorption`` block."""
    src = case.get("absorption", {})
    return {"n_rays": int(raytrace_cfg.get("n_rays") or src.get("rays", 20000)),
            "method": raytrace_cfg.get("method") or src.get("method", "exact"),
            "sampling": raytrace_cfg.get("sampling", "sobol"),
            "check_convergence": bool(raytrace_cfg.get("check_convergence", True))}


def trace_sweep(case: dict, raytrace_cfg: dict, seed: int) -> pd.DataFrame:
    """Sweep e_abs(r) over the optics' default overlap grid for the case's material.

    Returns a DataFrame with :data:`SWEEP_COLUMNS` and the settings in ``attrs``.
    """
    from sintercal.optics import DoubletOptics, sweep_absorption

    s = trace_settings(case, raytrace_cfg)
    optics = DoubletOptics.from_material(case["material"])
    sw = sweep_absorption(optics, None, s["n_rays"], int(seed), s["method"], s["sampling"],
                          check_convergence=s["check_convergence"])
    table = pd.DataFrame({k: np.asarray(getattr(sw, k), dtype=float) for k in SWEEP_COLUMNS})
    table.attrs.update(n_rays=s["n_rays"], method=s["method"], sampling=s["sampling"],
                       seed=int(seed), converged=bool(sw.converged),
                       miss_overlap_ratio=float(optics.miss_overlap_ratio),
                       material=str(case["material"]["name"]),
                       source="sintercal.optics.sweep_absorption")
    return table


def write_raytrace(h5_path, csv_path, table: pd.DataFrame) -> None:
    """Write the sweep as HDF5 (one dataset per column, units as attributes) and CSV."""
    with h5py.File(h5_path, "w") as f:
        f.attrs.update(dict(table.attrs), unit_system="SI")
        for col in table.columns:
            f.create_dataset(col, data=table[col].to_numpy()).attrs["unit"] = SWEEP_UNITS.get(col, "-")
    write_csv(table, csv_path)


def read_raytrace(path) -> pd.DataFrame:
    """Read ``raytrace.h5`` (attributes in ``DataFrame.attrs``)."""
    with h5py.File(path, "r") as f:
        table = pd.DataFrame({k: f[k][()] for k in SWEEP_COLUMNS})
        table.attrs.update({k: (v.item() if isinstance(v, np.generic) else v)
                            for k, v in f.attrs.items()})
    return table


def fit_absorption(case: dict, sweep: pd.DataFrame, n_points: int):
    """Fit the traced curve with :func:`sintercal.optics.fit_absorption_curve` and tabulate it.

    Returns
    -------
    fit : AbsorptionFit or None
        None for cases whose DEM does not use the traced curve (no laser, or
        ``absorption.source: constant``).
    table : tuple
        ``(r_grid, e1, e2)`` on a uniform grid (zeros without laser, the case's constants for a
        constant source).
    source : str
    """
    from sintercal.optics import fit_absorption_curve

    src = case.get("absorption", {})
    if not has_laser(case) or src.get("source") == "constant":
        r = np.linspace(float(sweep["overlap_ratio"].min()), 1.0, int(n_points))
        if has_laser(case):
            table = (r, np.full_like(r, float(src["particle1"])), np.full_like(r, float(src["particle2"])))
            return None, table, "case absorption block (constant)"
        return None, (r, np.zeros_like(r), np.zeros_like(r)), "no laser"
    meta = {k: sweep.attrs[k] for k in ("n_rays", "method", "sampling", "seed", "material")}
    fit = fit_absorption_curve(sweep["overlap_ratio"], sweep["e_abs_particle1"],
                               sweep["e_abs_particle2"], float(sweep.attrs["miss_overlap_ratio"]),
                               std_error=sweep["std_error"], meta=meta)
    return fit, fit.tabulate(int(n_points)), "sintercal.optics.fit_absorption_curve"


def write_absorption(h5_path, csv_path, fit, table, source: str) -> None:
    """Write the fit (optics layout) or, without a fit, just ``/table``; and the table as CSV."""
    r, e1, e2 = (np.asarray(a, dtype=float) for a in table)
    if fit is not None:
        from sintercal.optics.io import write_hdf5

        write_hdf5(h5_path, fit, (r, e1, e2))
    else:
        with h5py.File(h5_path, "w") as f:
            t = f.create_group("table")
            for name, values in (("overlap_ratio", r), ("e_abs_particle1", e1), ("e_abs_particle2", e2)):
                t.create_dataset(name, data=values).attrs["units"] = "1"
    with h5py.File(h5_path, "a") as f:
        f.attrs["source"] = source
        f.attrs["unit_system"] = "SI"
    write_csv(pd.DataFrame({"overlap_ratio": r, "e_abs_particle1": e1, "e_abs_particle2": e2}),
              csv_path)


def engine_absorption(case: dict, path):
    """``(r0, dr, e1, e2)`` for :func:`sintercal.engine.build_scene`, or ``None`` (engine default).

    Raises
    ------
    ValueError
        If the table in ``path`` is not on a uniform grid (the engine needs r0 + k dr).
    """
    if not has_laser(case) or case.get("absorption", {}).get("source") != "raytrace":
        return None
    with h5py.File(path, "r") as f:
        t = {k: f["table"][k][()] for k in ("overlap_ratio", "e_abs_particle1", "e_abs_particle2")}
    r = np.asarray(t["overlap_ratio"], dtype=float)
    dr = np.diff(r)
    if r.size < 2 or not np.allclose(dr, dr[0], rtol=1e-9, atol=1e-12):
        raise ValueError(f"{path}: /table/overlap_ratio is not uniform (engine needs r0 + k dr)")
    return (float(r[0]), float(dr[0]), np.ascontiguousarray(t["e_abs_particle1"], dtype=float),
            np.ascontiguousarray(t["e_abs_particle2"], dtype=float))
