"""``results/{case}/calibration.h5``: the whole run in one file.

``calibration.h5`` layout (SI units; a CF-style ``units`` attribute on every dataset: one string,
or for a dataset of several parameters or columns an array of strings, one per column, beside
``names``; series named ``<experiment>.<observable>``, :mod:`sintercal.calibration.naming`)::

    /                attrs: schema_version, sintercal_version, git_commit, unit_system="SI",
                            seed, root_seed, case, workflow_config (YAML), case_file (text),
                            plus the calibration store's run metadata (settings, space, observations)
    /raytrace/       copy of raytrace.h5
    /absorption_fit/ copy of absorption_fit.h5
    /experiment/<series>/    times_s [T] (units "s"), values [d, T] (attrs: units, observables;
                             group attrs: inverse_weights, noise)
    /iterations/NNN/ sintercal.calibration.store layout (write_record), simulations by series name
    /posterior/      mean, std, q05, q50, q95, best and their MC errors [p] (attrs: names, units);
                     samples [M, p] (attrs: names, units), weights [M] (pooled
                     deterministic-mixture weights, units "1");
                     group attrs: names, units, beta, sigma, at_posterior, converged, ess (pooled,
                     in samples), n_total, at_bound (bool [p], per parameter of names), iteration
    /evidence/       attrs: log_evidence, mc_error, n_simulations, at_posterior
"""

from __future__ import annotations

import json
import subprocess
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import yaml

from ..config import Case


SCHEMA_VERSION = 2


def git_commit(cwd=".") -> str:
    """The working tree's commit (``unknown`` outside git)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                             text=True, timeout=10, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _copy_file(dst_group, src_path):
    with h5py.File(src_path, "r") as src:
        for k, v in src.attrs.items():
            dst_group.attrs[k] = v
        for k in src:
            src.copy(src[k], dst_group, name=k)


def write_calibration(path, *, case: Case, workflow_config: dict, seed: int, root_seed: int,
                      space, observations, settings, records, pool, raytrace_path,
                      absorption, record_files: dict | None = None) -> Path:
    """Write ``results/{case}/calibration.h5`` (a fresh file; one writer).

    ``pool`` is :func:`sintercal.calibration.pooled` of ``records``; ``absorption`` the table the
    engine used: an ``absorption_fit.h5`` to copy, or ``(table, source)`` of a case that does not
    take the traced curve (:func:`sintercal.io.absorption.constant_absorption`); ``raytrace_path``
    the material's ``raytrace.h5`` (None: no ``raytrace`` group); ``record_files``
    (``{iteration: store file}``, :meth:`~sintercal.calibration.store.DirectoryStore.record_files`)
    the store files the records were read from, whose groups are copied as they are (a long
    pooled run's iterations hold gigabytes of curves) instead of written again.
    """
    from sintercal.io.absorption import write_table_group
    from sintercal.calibration import write_metadata, write_record
    from sintercal.calibration.naming import cf_unit, series_name, split_observable
    from sintercal.calibration.store import copy_record, run_metadata

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    write_metadata(path, run_metadata(space, observations, settings, root_seed))
    for r in records:
        source = (record_files or {}).get(r.iteration)
        if source is None:
            write_record(path, r, space)
        else:
            copy_record(source, path, r.iteration)
    last = records[-1]
    post = last.posterior
    try:
        version = metadata.version("sintercal")
    except metadata.PackageNotFoundError:
        version = "unknown"

    def number(x):
        return float("nan") if x is None else float(x)

    with h5py.File(path, "a") as f:
        f.attrs.update(schema_version=SCHEMA_VERSION, sintercal_version=version,
                       git_commit=git_commit(Path(case.source_dir)), unit_system="SI",
                       seed=int(seed), root_seed=int(root_seed), case=case.name,
                       likelihood=settings.likelihood,
                       workflow_config=yaml.safe_dump(workflow_config, sort_keys=True),
                       case_file=Path(case.source_file).read_text())
        for g in f["iterations"].values():  # the simulations under the series' output names
            renamed = [k for k in g.get("simulations", {}) if series_name(k) != k]
            for old in renamed:
                g["simulations"].move(old, series_name(old))
                g["simulations"][series_name(old)].attrs["name"] = series_name(old)
            if renamed and "checksum" in g.attrs:
                # the checksum is the store file's group's, which holds the likelihood's names: kept
                # as such rather than rehashing gigabytes to a checksum nothing reads here
                g.attrs["store_checksum"] = g.attrs["checksum"]
                del g.attrs["checksum"]
        if raytrace_path is not None:  # a scene without a laser pair traces nothing
            _copy_file(f.create_group("raytrace"), raytrace_path)
        if isinstance(absorption, tuple):
            write_table_group(f.create_group("absorption_fit"), *absorption)
        else:
            _copy_file(f.create_group("absorption_fit"), absorption)
        eg = f.create_group("experiment")
        for exp in observations:
            g = eg.create_group(series_name(exp.name))
            g.create_dataset("times_s", data=exp.times).attrs["units"] = "s"
            d = g.create_dataset("values", data=exp.values)
            names, units = zip(*map(split_observable, exp.observables))
            d.attrs.update(units=units[0] if len(units) == 1 else list(units),
                           observables=list(names))
            g.attrs["inverse_weights"] = exp.inverse_weights
            g.attrs["noise"] = json.dumps(None if exp.noise is None else exp.noise.to_dict())
        pg = f.create_group("posterior")
        units = [cf_unit(u) for u in space.units]
        pg.attrs.update(names=list(space.names), units=units,
                        beta=number(last.beta), sigma=number(last.sigma),
                        at_posterior=bool(last.at_posterior), converged=bool(last.converged),
                        ess=float(post.ess * post.n_total), n_total=int(post.n_total),
                        at_bound=np.array([n in post.at_bound for n in space.names]),
                        iteration=int(last.iteration),
                        weighting="deterministic mixture over all iterations")
        for k in ("mean", "std", "q05", "q50", "q95", "best", "mean_se", "q05_se", "q50_se",
                  "q95_se"):
            pg.create_dataset(k, data=getattr(post, k)).attrs.update(names=list(space.names),
                                                                     units=units)
        pg.create_dataset("samples", data=pool["theta"]).attrs.update(names=list(space.names),
                                                                       units=units)
        pg.create_dataset("weights", data=pool["weights"]).attrs["units"] = "1"
        ev = f.create_group("evidence")
        ev.attrs.update(log_evidence=number(last.log_evidence),
                        mc_error=number(last.log_evidence_se),
                        n_simulations=int(sum(r.n_samples for r in records)),
                        at_posterior=bool(last.at_posterior),
                        estimator="deterministic-mixture importance sampling of prior x likelihood "
                                  "over all iterations' samples")
    return path


def read_absorption_used(path) -> pd.DataFrame:
    """The absorption table the engine used, from a ``calibration.h5``: ``overlap_ratio,
    e_abs_particle1, e_abs_particle2`` [-] (its ``absorption_fit/table``)."""
    with h5py.File(path, "r") as f:
        t = f["absorption_fit/table"]
        return pd.DataFrame({k: t[k][()] for k in ("overlap_ratio", "e_abs_particle1", "e_abs_particle2")})
