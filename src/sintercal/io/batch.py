"""One DEM batch per HDF5 file (one writer per file), and gathering batches in order.

Layout of ``batch_BBB.h5``::

    /            attrs: case, iteration, batch, start, stop, n_samples, unit_system="SI"
    params [n, p]        attrs: names, units
    <experiment>/        attrs: wall_time_s
        times_s [K]              attrs: units="s"
        neck_ratio [n, K]        attrs: units="1"
        temperature_K [n, 2, K]  attrs: units="K"
        pair_temperature_K [n, K] attrs: units="K", mode
        status [n] (int64)       0 ok, non-zero: failed sample (rows NaN)
        handover_s [n]           attrs: units="s"; when the sample went quasi-static (0: throughout, inf: never)
        lag [n]                  attrs: units="1"; validity number of its quasi-static part (NaN: none)
    <experiment> attrs also: dt_s, fidelity (the model requested: auto, dynamic or quasistatic)

These are the pair scene's arrays; another scene kind's runs name theirs in ``run["units"]``
(array key -> unit), and those are written and read back the same way. The engine diagnostics a
local run keeps beside its filter store (``dem_NNN.h5``) have this layout without the time
series: ``params`` and, per experiment, the per-sample arrays and the attributes.
"""

from __future__ import annotations

import logging
from pathlib import Path

import h5py
import numpy as np

from ..atomic import write_atomically

log = logging.getLogger(__name__)

#: CF units of the pair scene's datasets (sintercal.calibration.naming)
PAIR_UNITS = {"times_s": "s", "neck_ratio": "1", "temperature_K": "K", "pair_temperature_K": "K",
          "status": "1", "handover_s": "s", "lag": "1"}


def batch_slices(n_samples: int, batch_size: int) -> list[slice]:
    """Contiguous slices of ``batch_size`` rows covering ``n_samples`` (the last may be shorter)."""
    if n_samples < 1 or batch_size < 1:
        raise ValueError(f"n_samples and batch_size must be >= 1, got {n_samples}, {batch_size}")
    return [slice(a, min(a + batch_size, n_samples)) for a in range(0, n_samples, batch_size)]


def n_batches(n_samples: int, batch_size: int) -> int:
    """Number of batch jobs of one iteration."""
    return len(batch_slices(n_samples, batch_size))


def write_batch(path, *, case: str, iteration: int, batch: int, rows: slice, samples: np.ndarray,
                names, units, runs: dict, temperature_mode: str = "mean", curves: bool = True) -> None:
    """Write one batch (``runs`` from :func:`sintercal.problem.simulate_samples`), atomically: to a
    temporary file renamed into place, so that a run killed while writing leaves no half file.

    ``curves=False`` keeps only the arrays of one value per sample (``status``, ``handover_s``,
    ``lag``) beside the wall time, step and fidelity: the engine diagnostics kept beside a filter
    store, whose iteration files already hold the curves the filter scored (the time series would
    double the store's size, and the particles' own temperatures triple it).
    """
    write_atomically(path, lambda tmp: _write_batch_file(
        tmp, case=case, iteration=iteration, batch=batch, rows=rows, samples=samples, names=names,
        units=units, runs=runs, temperature_mode=temperature_mode, curves=curves))


def _write_batch_file(tmp, *, case, iteration, batch, rows, samples, names, units, runs, temperature_mode,
                      curves):
    from sintercal.calibration.naming import cf_unit

    with h5py.File(tmp, "w") as f:
        f.attrs.update(case=case, iteration=int(iteration), batch=int(batch), start=int(rows.start),
                       stop=int(rows.stop), n_samples=int(len(samples)), unit_system="SI")
        ds = f.create_dataset("params", data=np.asarray(samples, dtype=float))
        ds.attrs.update(names=list(names), units=[cf_unit(u) for u in units])
        for exp, run in runs.items():
            g = f.create_group(exp)
            g.attrs["wall_time_s"] = float(run["wall_time_s"])
            g.attrs["dt_s"] = float(run["dt_s"])
            g.attrs["fidelity"] = str(run.get("fidelity", "dynamic"))
            for key, unit in _units(run).items():
                if not (curves or _per_sample(key, run[key], len(samples))):
                    continue
                d = g.create_dataset(key, data=run[key])
                d.attrs["units"] = unit
            if "pair_temperature_K" in g:
                g["pair_temperature_K"].attrs["mode"] = temperature_mode


def _per_sample(key: str, values, n: int) -> bool:
    """Whether a run's array holds one value per sample (not the output times, not a series)."""
    return key != "times_s" and np.ndim(values) == 1 and len(values) == n


def _units(run: dict) -> dict:
    """The arrays of one experiment's run that a batch file keeps, with their units."""
    return {**{k: u for k, u in PAIR_UNITS.items() if k in run}, **run.get("units", {})}


def read_batches(paths) -> tuple[np.ndarray, dict]:
    """Concatenate batch files in row order.

    Returns
    -------
    samples : numpy.ndarray, shape (N, p)
    runs : dict
        As :func:`sintercal.problem.simulate_samples`, with ``wall_time_s`` summed over batches.

    Raises
    ------
    ValueError
        When the batches do not tile ``0..N`` contiguously or disagree on the output times.
    """
    parts = []
    for path in paths:
        with h5py.File(path, "r") as f:
            part = {"start": int(f.attrs["start"]), "stop": int(f.attrs["stop"]),
                    "params": f["params"][()], "path": str(path), "runs": {}}
            for exp in (k for k in f if isinstance(f[k], h5py.Group)):
                g = f[exp]
                part["runs"][exp] = {k: g[k][()] for k in g}
                part["runs"][exp]["wall_time_s"] = float(g.attrs["wall_time_s"])
                part["runs"][exp]["dt_s"] = float(g.attrs["dt_s"])
                part["runs"][exp]["fidelity"] = str(g.attrs.get("fidelity", "dynamic"))
            parts.append(part)
    if not parts:
        raise ValueError("no batch files to gather")
    parts.sort(key=lambda p: p["start"])
    expect = 0
    for p in parts:
        if p["start"] != expect:
            raise ValueError(f"{p['path']}: batch starts at row {p['start']}, expected {expect}")
        expect = p["stop"]
    samples = np.concatenate([p["params"] for p in parts])
    runs = {}
    for exp in parts[0]["runs"]:
        t = parts[0]["runs"][exp]["times_s"]
        for p in parts[1:]:
            if not np.array_equal(p["runs"][exp]["times_s"], t):
                raise ValueError(f"{p['path']}: output times of {exp!r} differ from the first batch")
        runs[exp] = {k: np.concatenate([p["runs"][exp][k] for p in parts]) for k in parts[0]["runs"][exp]
                     if k not in ("times_s", "wall_time_s", "dt_s", "fidelity")}
        runs[exp]["times_s"] = t
        runs[exp]["dt_s"] = parts[0]["runs"][exp]["dt_s"]
        runs[exp]["fidelity"] = parts[0]["runs"][exp]["fidelity"]
        runs[exp]["wall_time_s"] = float(sum(p["runs"][exp]["wall_time_s"] for p in parts))
    return samples, runs


def read_wall_times_of_store(store_dir) -> dict:
    """``{iteration: engine wall time [s]}`` of the ``dem_NNN.h5`` batch files beside a store.

    These are diagnostics: a file that cannot be read (a damaged or foreign file) is reported and
    left out, its iteration's wall time unknown.
    """
    out = {}
    for path in sorted(Path(store_dir).glob("dem_[0-9][0-9][0-9].h5")):
        try:
            with h5py.File(path, "r") as f:
                out[int(f.attrs["iteration"])] = float(sum(
                    f[k].attrs["wall_time_s"] for k in f if isinstance(f[k], h5py.Group)))
        except (OSError, KeyError) as exc:
            log.warning("%s: unreadable engine diagnostics (%s); its wall time is left out", path, exc)
    return out


def read_samples(path) -> tuple[int, np.ndarray]:
    """``(iteration, samples[N, p])`` of a one-iteration store file, read with h5py only.

    Avoids importing :mod:`sintercal.calibration` (and scikit-learn) in DEM jobs; the layout is
    the calibration store's ``/iterations/NNN/params``.
    """
    with h5py.File(path, "r") as f:
        groups = list(f["iterations"].values()) if "iterations" in f else []
        if len(groups) != 1:
            raise ValueError(f"{path}: expected exactly one iteration group, found {len(groups)}")
        g = groups[0]
        return int(g.attrs["iteration"]), g["params"][()]
