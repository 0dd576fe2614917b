"""HDF5 persistence, one group per iteration, growable and resumable (never pickle).

Layout (all arrays float64 unless noted)::

    /                      attrs: schema_version, created_by, *_version (libraries), root_seed,
                                  settings, space, observations (JSON text)
    /iterations/NNN/       attrs: iteration, root_seed, random_state, n_samples, status, checksum
        params [N, p]          attrs: names, units (CF, one per column), scale, lower, upper
        log_proposal [N]       log density of the generating proposal (unit coordinates)
        proposal/              attrs: kind ("uniform" | "gaussian_mixture"), coordinates
            weights [K], means [K, p], covariances [K, p, p]
        simulations/<exp>/     attrs: name
            times [T_sim] (units "s"), curves [N, d, T_sim] (units: the series')
        analysis/              attrs: sigma, ess, ess_target, reachable, converged, n_data, log_det,
                                      beta, ess_pooled, log_evidence, log_evidence_se
            chi2 [N], failed [N] (bool), log_likelihood [N],
            weights [N_tot]    pooled weights of iterations 0..NNN in iteration order
        posterior/             attrs: names, ess, n_total, at_bound (names, strings)
            mean, std, q05, q50, q95, best, mean_se, var_se, q05_se, q50_se, q95_se [p]

``checksum`` is the SHA-256 of everything in the group (its attributes, every dataset's name,
dtype, shape and bytes, every sub-group's attributes): reading an iteration whose content no longer
matches it -- curves or log-likelihoods edited afterwards -- raises :class:`StoreError` naming the
file, instead of using the edited values.

A pipeline job may write a single iteration into its own file; :func:`read_records` merges any
number of files by iteration index. :class:`DirectoryStore` keeps one such file per iteration in a
folder and replaces each atomically, so a run killed at any instant resumes from its last
complete step (one persisted population per iteration).
"""

from __future__ import annotations

import hashlib
import json
import logging
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np

from ..atomic import write_atomically
from ..errors import StoreError
from .naming import cf_unit, series_unit, squared_unit
from .posterior import PosteriorSummary
from .proposal import PRIOR_DESIGN, Mixture
from .record import IterationRecord

SCHEMA_VERSION = 3  # 3: per-iteration checksum
#: what to do about a damaged or edited file, appended to every StoreError
_RECOVER = ("delete it, or the whole store folder, and rerun: the iterations are recomputed from the "
            "configuration (same seeds, same results)")
#: analysis attributes of the bayesian likelihood (absent in grainlearning-only stores)
_OPTIONAL = ("beta", "ess_pooled", "log_evidence", "log_evidence_se")
log = logging.getLogger("sintercal.calibration")
_LIBS = ("sintercal", "numpy", "scipy", "scikit-learn", "h5py")


def _version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def run_metadata(space, observations, settings, root_seed) -> dict:
    """Root attributes identifying a run (compared on resume)."""
    meta = {"settings": json.dumps(settings.to_dict(), sort_keys=True),
            "space": json.dumps(space.to_dict(), sort_keys=True),
            "observations": json.dumps(observations.to_dict(), sort_keys=True),
            "root_seed": int(root_seed)}
    if settings.first_design == "prior" and space.population is not None:
        meta["first_design"] = "population_prior"  # iteration 0's weights assume that design
    return meta


def write_metadata(path, meta: dict):
    """Write root attributes (plus schema and library versions) to ``path``."""
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["created_by"] = "sintercal.calibration"
        for lib in _LIBS:
            f.attrs[f"{lib.replace('-', '_')}_version"] = _version(lib)
        for k, v in meta.items():
            f.attrs[k] = v


class _Unreadable(StoreError):
    """An existing file that HDF5 cannot open (truncated, overwritten)."""


def _open(path):
    """``h5py.File(path, "r")``, or a :class:`StoreError` naming the path for a damaged file."""
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        if not Path(path).exists():
            raise
        raise _Unreadable(f"{path}: not a readable HDF5 file ({exc}); {_RECOVER}") from None


def read_metadata(path) -> dict:
    """Root attributes of a store as a plain dict.

    Raises
    ------
    StoreError
        For a file that exists but is no readable HDF5 file (truncated, overwritten).
    """
    with _open(path) as f:
        return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}


def _update(h, name: str, value) -> None:
    """Feed a name and an attribute's or dataset's value into the hash ``h``."""
    value = np.asarray(value)
    h.update(f"{name}|{value.dtype.kind}|{value.shape}|".encode())
    # strings and lists of strings come back as str or object arrays: hash their text, not pointers
    h.update(repr(value.tolist()).encode() if value.dtype.kind in "OSU" else value.tobytes())


def checksum(group) -> str:
    """SHA-256 (hex) of an iteration group's content: its attributes but ``checksum``, and every
    member's name, attributes and (datasets) dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    members = []
    group.visititems(lambda name, obj: members.append((name, obj)))
    for name, obj in [("", group), *sorted(members, key=lambda m: m[0])]:
        for key in sorted(obj.attrs):
            if not (obj is group and key == "checksum"):
                _update(h, f"{name}@{key}", obj.attrs[key])
        if isinstance(obj, h5py.Dataset):
            _update(h, name, obj[()])
    return h.hexdigest()


def copy_record(source, path, iteration: int) -> None:
    """Copy the group ``/iterations/NNN`` of a store's iteration file ``source`` into ``path``:
    what :func:`write_record` of the record read from it writes (the same attributes, datasets
    and checksum), without writing and hashing its datasets again in Python."""
    name = f"{int(iteration):03d}"
    with h5py.File(source, "r") as src, h5py.File(path, "a") as dst:
        src.copy(src[f"iterations/{name}"], dst.require_group("iterations"), name=name)


def _status(rec):
    return "analysed" if rec.analysed else "simulated" if rec.simulations else "proposed"


def write_record(path, record: IterationRecord, space=None):
    """Write (or rewrite) the group ``/iterations/NNN`` of ``record`` in ``path``."""
    with h5py.File(path, "a") as f:
        name = f"iterations/{record.iteration:03d}"
        if name in f:
            del f[name]
        g = f.create_group(name)
        g.attrs.update(iteration=record.iteration, root_seed=record.root_seed,
                       random_state=record.random_state, n_samples=record.n_samples,
                       status=_status(record))
        ds = g.create_dataset("params", data=record.samples)
        if space is not None:
            ds.attrs.update(names=list(space.names), units=[cf_unit(u) for u in space.units],
                            scale=list(space.scales), lower=space.lower, upper=space.upper)
        g.create_dataset("log_proposal", data=record.log_proposal).attrs["units"] = "1"
        pg = g.create_group("proposal")
        pg.attrs["coordinates"] = "logit of unit coordinates"
        if record.proposal is None:
            pg.attrs["kind"] = "uniform"
        elif record.proposal is PRIOR_DESIGN:
            pg.attrs["kind"] = "prior"
        else:
            pg.attrs["kind"] = "gaussian_mixture"
            for k, v in record.proposal.to_dict().items():  # in logit coordinates
                pg.create_dataset(k, data=v).attrs["units"] = "1"
        if record.simulations:
            sg = g.create_group("simulations")
            for exp, (times, curves) in record.simulations.items():
                eg = sg.create_group(exp)
                eg.attrs["name"] = exp
                eg.create_dataset("times", data=np.asarray(times, dtype=float)).attrs["units"] = "s"
                eg.create_dataset("curves", data=np.asarray(curves, dtype=float)).attrs["units"] = \
                    series_unit(exp)
        if record.analysed:
            ag = g.create_group("analysis")
            ag.attrs.update(sigma=record.sigma, ess=record.ess, ess_target=record.ess_target,
                            reachable=bool(record.reachable), converged=bool(record.converged),
                            n_data=record.n_data, log_det=record.log_det)
            for k in _OPTIONAL:
                if getattr(record, k) is not None:
                    ag.attrs[k] = float(getattr(record, k))
            for k in ("chi2", "log_likelihood", "weights"):
                ag.create_dataset(k, data=getattr(record, k)).attrs["units"] = "1"
            ag.create_dataset("failed", data=~np.isfinite(record.chi2))
        if record.densities is not None:  # the cluster path's share of the proposals' densities
            dg = g.create_group("densities")
            dg.attrs["coordinates"] = "log density in unit coordinates"
            for k in ("block", "row"):
                dg.create_dataset(k, data=np.asarray(record.densities[k], dtype=float)).attrs["units"] = "1"
        if record.posterior is not None:
            post = record.posterior
            qg = g.create_group("posterior")
            # a string array even when empty (a plain empty list is stored as float64)
            qg.attrs.update(names=list(post.names), ess=post.ess, n_total=post.n_total,
                            at_bound=np.array(post.at_bound, dtype=h5py.string_dtype()))
            for k in PosteriorSummary.ARRAYS:
                ds = qg.create_dataset(k, data=getattr(post, k))
                if space is not None:  # the parameters' units; var_se is in their squares
                    ds.attrs["units"] = [squared_unit(u) if k == "var_se" else cf_unit(u)
                                         for u in space.units]
        g.attrs["checksum"] = checksum(g)


def _read_group(g) -> IterationRecord:
    a = g.attrs
    rec = IterationRecord(int(a["iteration"]), g["params"][()], g["log_proposal"][()],
                          root_seed=int(a["root_seed"]), random_state=int(a["random_state"]))
    kind = g["proposal"].attrs["kind"]
    if kind == "gaussian_mixture":
        p = g["proposal"]
        rec.proposal = Mixture(p["weights"][()], p["means"][()], p["covariances"][()])
    elif kind == "prior" or (rec.iteration == 0 and np.any(rec.log_proposal != 0.0)):
        rec.proposal = PRIOR_DESIGN  # (a uniform design's log density is 0 everywhere)
    if "simulations" in g:
        rec.simulations = {k: (v["times"][()], v["curves"][()])
                           for k, v in g["simulations"].items()}
    if "analysis" in g:
        an = g["analysis"]
        for k in ("chi2", "log_likelihood", "weights"):
            setattr(rec, k, an[k][()])
        rec.sigma, rec.ess = float(an.attrs["sigma"]), float(an.attrs["ess"])
        rec.ess_target = float(an.attrs["ess_target"])
        rec.reachable, rec.converged = bool(an.attrs["reachable"]), bool(an.attrs["converged"])
        rec.n_data, rec.log_det = int(an.attrs["n_data"]), float(an.attrs["log_det"])
        for k in _OPTIONAL:
            if k in an.attrs:
                setattr(rec, k, float(an.attrs[k]))
    if "densities" in g:
        rec.densities = {k: g["densities"][k][()] for k in ("block", "row")}
    if "posterior" in g:
        q = g["posterior"]
        rec.posterior = PosteriorSummary(
            names=tuple(str(n) for n in q.attrs["names"]),
            **{k: q[k][()] for k in PosteriorSummary.ARRAYS},
            ess=float(q.attrs["ess"]), n_total=int(q.attrs["n_total"]),
            at_bound=tuple(str(n) for n in q.attrs["at_bound"]))
    return rec


def read_records(paths) -> list[IterationRecord]:
    """All iteration records in one or more stores, sorted by iteration.

    Raises
    ------
    ValueError
        When two files hold the same iteration.
    StoreError
        For a file that is no readable HDF5 file, or an iteration whose content does not match its
        checksum (edited after it was written).
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out = {}
    for path in paths:
        with _open(path) as f:
            for g in (f["iterations"].values() if "iterations" in f else []):
                stored = g.attrs.get("checksum")
                if stored is None:
                    raise StoreError(f"{path}: iteration group {g.name} has no checksum (written "
                                     f"before schema version 3, or edited); {_RECOVER}")
                if stored != checksum(g):
                    raise StoreError(f"{path}: iteration group {g.name} does not match the checksum "
                                     f"written with it: the file was edited or damaged; {_RECOVER}")
                rec = _read_group(g)
                if rec.iteration in out:
                    raise ValueError(f"iteration {rec.iteration} appears twice ({path})")
                out[rec.iteration] = rec
    return [out[k] for k in sorted(out)]


class DirectoryStore:
    """A run's iterations, one HDF5 file each in a folder, each replaced atomically.

    ``run.h5`` holds the run's metadata (:func:`run_metadata`); ``iteration_NNN.h5`` one
    :class:`IterationRecord` as written by :func:`write_record`. A file is written next to its
    final name and renamed over it, so readers never see a half-written iteration. An iteration
    file that cannot be read (truncated) is reported with its name and set aside together with
    every later iteration (they depend on it), so the run recomputes them. One whose content does
    not match its checksum (edited), that holds another iteration than its name says (copied over
    another) or a damaged ``run.h5`` raises :class:`StoreError` naming the file: such a store is not
    used, nor silently repaired.
    """

    def __init__(self, path):
        self.path = Path(path)

    @property
    def metadata_path(self) -> Path:
        return self.path / "run.h5"

    def iteration_path(self, iteration: int) -> Path:
        return self.path / f"iteration_{int(iteration):03d}.h5"

    def exists(self) -> bool:
        return self.metadata_path.exists()

    def write_metadata(self, meta: dict):
        self.path.mkdir(parents=True, exist_ok=True)
        write_atomically(self.metadata_path, lambda tmp: write_metadata(tmp, meta))

    def read_metadata(self) -> dict:
        try:
            return read_metadata(self.metadata_path)
        except StoreError as exc:
            raise StoreError(f"{exc} (store folder {self.path})") from None

    def record_files(self, records) -> dict:
        """``{iteration: file}`` of ``records`` as read from this store (:meth:`read`), for
        :func:`copy_record`."""
        return {r.iteration: self.iteration_path(r.iteration) for r in records}

    def write(self, record: IterationRecord, space=None):
        write_atomically(self.iteration_path(record.iteration),
                     lambda tmp: write_record(tmp, record, space))

    def read(self) -> list[IterationRecord]:
        """The consecutive readable iterations 0, 1, ... (see the class docstring)."""
        records = []
        files = sorted(self.path.glob("iteration_[0-9][0-9][0-9].h5"))
        for k, path in enumerate(files):
            try:
                if path != self.iteration_path(k):
                    raise OSError(f"iteration {k} is missing before it")
                (rec,) = read_records(path)
            except (_Unreadable, OSError, KeyError, ValueError) as exc:
                # cut short (truncated): set it and every later iteration aside and recompute them
                later = files[k:]
                log.warning("%s: unreadable (%s); recomputing it and %d later iteration(s)",
                            path, exc, len(later) - 1)
                for bad in later:
                    bad.rename(bad.with_name(bad.name + ".unreadable"))
                break
            except StoreError as exc:  # edited: refused, not repaired behind the user's back
                raise StoreError(f"{exc} (store folder {self.path})") from None
            if rec.iteration != k:  # a file copied over another
                raise StoreError(f"{path}: holds iteration {rec.iteration}, not {k} as its name says "
                                 f"(copied over?); {_RECOVER} (store folder {self.path})")
            records.append(rec)
        return records
