"""Ray-trace grid and absorption table files (HDF5 + CSV), and the table handed to the engine.

``raytrace.h5`` / ``absorption_fit.h5`` hold one dataset per column of the CSV (``overlap_ratio`` =
r = δ/(2R) [-], ``e_abs_particle1``, ``e_abs_particle2`` [-], standard errors) and attributes
describing the source (n_rays, seed, method, optics function used).
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pandas as pd

from .tables import write_csv

TABLE_COLUMNS = ["overlap_ratio", "e_abs_particle1", "e_abs_particle2"]


def _has_laser(case) -> bool:
    laser = case["scene"].get("laser")
    return bool(laser) and float(laser.get("energy_J", 0.0)) > 0


def trace_settings(case: dict, raytrace_cfg: dict) -> dict:
    """Rays and method: the workflow config's values, else the case's ``absorption`` block."""
    src = case.get("absorption", {})
    return {"n_rays": int(raytrace_cfg.get("n_rays") or src.get("rays", 20000)),
            "method": raytrace_cfg.get("method") or src.get("method", "exact")}


def trace_grid(case: dict, raytrace_cfg: dict, seed: int) -> pd.DataFrame:
    """Absorbed fractions on ``n_points`` uniform r in [r_min, r_max] (``sintercal.optics``).

    Every grid point uses ``SeedSequence(seed, spawn_key=(k,))``; for a case without laser the
    table is empty of meaning and filled with zeros.
    """
    from sintercal.optics.tracer import DoubletOptics, trace_doublet

    r = np.linspace(raytrace_cfg["r_min"], raytrace_cfg["r_max"], raytrace_cfg["n_points"])
    s = trace_settings(case, raytrace_cfg)
    rows = []
    if _has_laser(case):
        optics = DoubletOptics.from_material(case["material"])
        for k, rk in enumerate(r):
            sk = int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1)[0] & 0x7FFFFFFF)
            res = trace_doublet(float(rk), optics, n_rays=s["n_rays"], seed=sk, method=s["method"])
            rows.append({"overlap_ratio": float(rk), "e_abs_particle1": res.e_abs_particle1,
                         "e_abs_particle2": res.e_abs_particle2,
                         "std_error_particle1": res.std_error_particle1,
                         "std_error_particle2": res.std_error_particle2,
                         "escaped": res.escaped, "seed": sk})
    else:
        rows = [{"overlap_ratio": float(rk), "e_abs_particle1": 0.0, "e_abs_particle2": 0.0,
                 "std_error_particle1": 0.0, "std_error_particle2": 0.0, "escaped": 1.0, "seed": -1}
                for rk in r]
    table = pd.DataFrame(rows)
    table.attrs.update(n_rays=s["n_rays"], method=s["method"], seed=int(seed),
                       laser=_has_laser(case), source="sintercal.optics.tracer.trace_doublet")
    return table


def _write_h5(path, table: pd.DataFrame):
    with h5py.File(path, "w") as f:
        for k, v in table.attrs.items():
            f.attrs[k] = v
        f.attrs["unit_system"] = "SI"
        for col in table.columns:
            f.create_dataset(col, data=table[col].to_numpy()).attrs["unit"] = "-"


def _read_h5(path) -> pd.DataFrame:
    with h5py.File(path, "r") as f:
        table = pd.DataFrame({k: f[k][()] for k in f})
        table.attrs.update({k: (v.item() if isinstance(v, np.generic) else v)
                            for k, v in f.attrs.items()})
    return table


def write_raytrace(h5_path, csv_path, table: pd.DataFrame) -> None:
    """Write the traced grid as HDF5 and CSV."""
    _write_h5(h5_path, table)
    write_csv(table, csv_path)


def read_raytrace(path) -> pd.DataFrame:
    """Read ``raytrace.h5`` (attributes in ``DataFrame.attrs``)."""
    return _read_h5(path)


def fit_absorption(case: dict, raytrace: pd.DataFrame, raytrace_cfg: dict, seed: int) -> pd.DataFrame:
    """The absorption table of a case on a uniform grid of r.

    Uses ``sintercal.optics.absorption_fit_for_material`` (the optics fit, tabulated) when the
    installed optics package provides it; otherwise the traced grid itself (piecewise linear), with
    ``attrs["source"]`` saying which. Cases without laser get zeros; ``absorption.source: constant``
    the case's constants.
    """
    src = case.get("absorption", {})
    r = raytrace["overlap_ratio"].to_numpy(float)
    attrs = {"seed": int(seed)}
    if not _has_laser(case):
        e1 = e2 = np.zeros_like(r)
        attrs["source"] = "no laser"
    elif src.get("source") == "constant":
        e1 = np.full_like(r, float(src["particle1"]))
        e2 = np.full_like(r, float(src["particle2"]))
        attrs["source"] = "case absorption block (constant)"
    else:
        try:
            from sintercal.optics import absorption_fit_for_material
        except ImportError:
            absorption_fit_for_material = None
        if absorption_fit_for_material is None:
            e1 = raytrace["e_abs_particle1"].to_numpy(float)
            e2 = raytrace["e_abs_particle2"].to_numpy(float)
            attrs["source"] = ("raytrace grid, piecewise linear (sintercal.optics has no "
                               "absorption_fit_for_material yet)")
        else:
            s = trace_settings(case, raytrace_cfg)
            fit = absorption_fit_for_material(case["material"], n_rays=s["n_rays"], seed=int(seed),
                                              method=s["method"])
            r, e1, e2 = (np.asarray(a, dtype=float) for a in fit.tabulate())
            attrs["source"] = "sintercal.optics.absorption_fit_for_material"
            try:
                attrs["fit"] = json.dumps(fit.to_dict(), sort_keys=True, default=float)
            except (TypeError, ValueError, AttributeError):
                pass
            attrs.update(n_rays=s["n_rays"], method=s["method"])
    table = pd.DataFrame({"overlap_ratio": r, "e_abs_particle1": e1, "e_abs_particle2": e2})
    table.attrs.update(attrs)
    return table


def write_absorption(h5_path, csv_path, table: pd.DataFrame) -> None:
    """Write the absorption table as HDF5 and CSV."""
    _write_h5(h5_path, table)
    write_csv(table, csv_path)


def engine_absorption(case: dict, path):
    """``(r0, dr, e1, e2)`` for :func:`sintercal.engine.build_scene`, or ``None`` (engine default).

    Raises
    ------
    ValueError
        If the grid in ``path`` is not uniform (the engine's table needs uniform spacing).
    """
    if not _has_laser(case) or case.get("absorption", {}).get("source") != "raytrace":
        return None
    t = _read_h5(path)
    r = t["overlap_ratio"].to_numpy(float)
    dr = np.diff(r)
    if r.size < 2 or not np.allclose(dr, dr[0], rtol=1e-9, atol=1e-12):
        raise ValueError(f"{path}: overlap_ratio grid is not uniform (engine needs r0 + k dr)")
    return (float(r[0]), float(dr[0]), np.ascontiguousarray(t["e_abs_particle1"].to_numpy(float)),
            np.ascontiguousarray(t["e_abs_particle2"].to_numpy(float)))
