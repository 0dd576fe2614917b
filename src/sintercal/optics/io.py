"""Storage of the absorbed-fraction curve and its fit: HDF5 (units in attributes), CSV, PNG."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from .fit import AbsorptionFit

#: Column name -> unit (dimensionless columns have no suffix; ``1`` below means dimensionless).
CURVE_COLUMNS = {
    "overlap_ratio": "1 (delta/(2R))",
    "overlap_m": "m",
    "e_abs_particle1": "1 (fraction of beam energy)",
    "e_abs_particle2": "1 (fraction of beam energy)",
    "e_abs_total": "1 (fraction of beam energy)",
    "std_error": "1 (Monte-Carlo standard error of e_abs_total)",
    "fit_particle1": "1 (fraction of beam energy)",
    "fit_particle2": "1 (fraction of beam energy)",
    "residual_particle1": "1 (traced - fit)",
    "residual_particle2": "1 (traced - fit)",
}


def curve_table(fit: AbsorptionFit) -> dict[str, np.ndarray]:
    """The traced curve, the fit at the same points and the residuals, as named columns."""
    f1, f2 = fit.evaluate(fit.r_data)
    radius = float(fit.meta.get("radius_m", np.nan))
    return {
        "overlap_ratio": fit.r_data, "overlap_m": 2.0 * radius * fit.r_data,
        "e_abs_particle1": fit.e1_data, "e_abs_particle2": fit.e2_data,
        "e_abs_total": fit.e1_data + fit.e2_data, "std_error": fit.std_error_data,
        "fit_particle1": f1, "fit_particle2": f2,
        "residual_particle1": fit.e1_data - f1, "residual_particle2": fit.e2_data - f2,
    }


def _mkparent(path) -> Path:
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_csv(path: str | os.PathLike, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns with a header row (``%.10g``)."""
    path = _mkparent(path)
    names = list(columns)
    rows = np.column_stack([np.asarray(columns[n], float) for n in names])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in rows:
            w.writerow([f"{v:.10g}" for v in row])


def write_hdf5(path: str | os.PathLike, fit: AbsorptionFit, table: tuple | None = None) -> None:
    """Write ``/curve`` (traced data + fit + residuals), ``/fit`` (:meth:`AbsorptionFit.to_dict`) and
    ``/table`` (the uniform r grid the engine interpolates) with units as attributes."""
    import h5py

    path = _mkparent(path)
    with h5py.File(path, "w") as h5:
        h5.attrs["argument"] = fit.argument
        cur = h5.create_group("curve")
        for name, values in curve_table(fit).items():
            ds = cur.create_dataset(name, data=np.asarray(values, float))
            ds.attrs["units"] = CURVE_COLUMNS[name]
        g = h5.create_group("fit")
        for k, v in fit.to_dict().items():
            if isinstance(v, np.ndarray):
                g.create_dataset(k, data=v)
            else:
                g.attrs[k] = v
        g.attrs["units_r"] = "1 (delta/(2R))"
        g.attrs["units_e"] = "1 (fraction of beam energy per particle)"
        r_grid, e1, e2 = table if table is not None else fit.tabulate()
        t = h5.create_group("table")
        for name, values, unit in (("overlap_ratio", r_grid, "1 (delta/(2R))"),
                                   ("e_abs_particle1", e1, "1"), ("e_abs_particle2", e2, "1")):
            t.create_dataset(name, data=values).attrs["units"] = unit


def read_fit_hdf5(path: str | os.PathLike) -> AbsorptionFit:
    """Read the fit written by :func:`write_hdf5`."""
    import h5py

    with h5py.File(path, "r") as h5:
        g = h5["fit"]
        d = {k: g[k][()] for k in g}
        d.update({k: g.attrs[k] for k in g.attrs if not k.startswith("units_")})
    return AbsorptionFit.from_dict(d)


def plot_fit(path: str | os.PathLike, fit: AbsorptionFit, title: str = "") -> None:
    """PNG of the traced curve (per particle and total), the fit, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = _mkparent(path)
    r_grid, f1, f2 = fit.tabulate(1001)
    res1, res2 = fit.residuals()
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(fit.r_data, fit.e1_data + fit.e2_data, "ko", ms=3, label="traced total")
    ax.plot(r_grid, f1 + f2, "k-", lw=1, label="fit total")
    ax.plot(fit.r_data, fit.e1_data, "s", ms=3, mfc="none", label="traced particle 1")
    ax.plot(fit.r_data, fit.e2_data, "^", ms=3, mfc="none", label="traced particle 2")
    ax.plot(r_grid, f1, "-", lw=1, label="fit per particle")
    for b in fit.breakpoints:
        ax.axvline(b, color="0.7", ls=":", lw=1)
    ax.set_ylabel("absorbed fraction e_abs")
    knots = ", ".join(f"{b:.3g}" for b in fit.breakpoints)
    ax.set_title(title or f"{fit.meta.get('material', '')} e_abs(δ/2R): knots {knots}, "
                 f"degrees {tuple(int(d) for d in fit.degrees)}, RMS {fit.rms_error:.1e}", fontsize=10)
    ax.legend(fontsize=8, loc="center right")
    axr.plot(fit.r_data, res1, "s", ms=3, mfc="none")
    axr.plot(fit.r_data, res2, "^", ms=3, mfc="none")
    axr.axhline(0.0, color="k", lw=0.5)
    axr.set_xlabel("overlap ratio r = δ/(2R)")
    axr.set_ylabel("residual")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
