"""Ray-trace sweep and absorption-fit files, and the table handed to the engine.

* ``raytrace.h5`` / ``raytrace.csv``: the sweep of :func:`sintercal.optics.sweep_absorption`
  (``overlap_ratio`` = r = δ/(2R) [-], absorbed fractions per particle [-], standard error of the
  total, escaped and cut-off fractions, change on doubling the rays, seconds per point).
* ``absorption_fit.h5``: :func:`sintercal.optics.io.write_hdf5` layout (``/curve``, ``/fit``,
  ``/table``); ``absorption_fit.csv``: the uniform ``/table`` the engine interpolates.

The trace depends on the material's optics and the trace settings only, not on the case: the
pipeline traces once per :func:`trace_spec` (``results/materials/<material>/<trace_key>/``) and
every case with that spec shares the files. Outside the pipeline (``sintercal simulate``, the
benchmarks) :func:`absorption_table` keeps the same ``absorption_fit.h5`` per spec in a user cache
(:func:`cache_dir`), so a material is traced and fitted once per tracer setting, not once per run.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from ..config import Case
from ..atomic import write_atomically
from ..config.case import has_laser, traced_material, uses_traced_absorption
from ..errors import InputError
from .seeds import job_seed
from .tables import write_csv

log = logging.getLogger(__name__)

SWEEP_COLUMNS = ("overlap_ratio", "e_abs_particle1", "e_abs_particle2", "std_error", "escaped",
                 "cut_off", "change_on_doubling", "seconds")
SWEEP_UNITS = {"seconds": "s"}


#: The workflow config's ``raytrace`` defaults (workflow/schemas/config.schema.yaml) and root seed
#: (config/config.yaml): without a config, :func:`case_trace_spec` traces as the default pipeline.
RAYTRACE_DEFAULTS = {"n_rays": None, "method": None, "sampling": "sobol", "check_convergence": True,
                     "table_points": 2001}
DEFAULT_ROOT_SEED = 0


def trace_settings(case: Case, raytrace_cfg: dict) -> dict:
    """Rays and method: the workflow config's values, else the case's ``absorption`` block."""
    src = case.absorption
    return {"n_rays": int(raytrace_cfg.get("n_rays") or src.rays),
            "method": raytrace_cfg.get("method") or src.method,
            "sampling": raytrace_cfg.get("sampling", "sobol"),
            "check_convergence": bool(raytrace_cfg.get("check_convergence", True))}


#: The material keys the tracer reads (:meth:`sintercal.optics.DoubletOptics.from_material`).
OPTICS_KEYS = {"radius_m": None, "optics": ("refractive_index", "attenuation_coefficient_1_m"),
               "laser": ("spot_radius_m", "beam_angle_from_normal_deg")}


def trace_spec(case: Case, raytrace_cfg: dict, seed: int, table_points: int) -> dict:
    """Everything the trace and its fit depend on (plain JSON types; nothing case-specific).

    Parameters
    ----------
    case : Case
        A loaded case (its ``material`` and ``absorption`` blocks are read, and the
        ``scene.radius_m`` and ``scene.laser`` beam settings that override the material's).
    raytrace_cfg : dict
        The workflow config's ``raytrace`` block.
    seed : int
        The trace's seed (the pipeline derives it from the root seed and the material name).
    table_points : int
        Points of the uniform table handed to the DEM.

    Returns
    -------
    dict
        ``material`` (name and the optics keys of :data:`OPTICS_KEYS`), ``settings``
        (:func:`trace_settings`), ``seed``, ``table_points``. Two cases with equal specs share one
        trace; :func:`trace_key` names it.
    """
    mat = traced_material(case)  # the case's own beam and radius, where it sets them
    material = {"name": str(mat["name"]), "radius_m": float(mat["radius_m"])}
    for block, keys in OPTICS_KEYS.items():
        if keys:
            material[block] = {k: float(mat[block][k]) for k in keys if k in mat.get(block, {})}
    return {"material": material, "settings": trace_settings(case, raytrace_cfg),
            "seed": int(seed), "table_points": int(table_points)}


def trace_key(spec: dict) -> str:
    """Short stable name of a :func:`trace_spec`: 12 hex digits of the SHA-256 of its JSON."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def case_trace_spec(case: Case, raytrace_cfg: dict | None = None, root_seed: int = DEFAULT_ROOT_SEED) -> dict:
    """The :func:`trace_spec` of a case's table, as the pipeline derives it from its config.

    Parameters
    ----------
    case : Case
        A loaded case.
    raytrace_cfg : dict, optional
        The workflow config's ``raytrace`` block; missing keys take :data:`RAYTRACE_DEFAULTS`.
    root_seed : int
        The workflow config's ``seed``; the trace's seed is its ``raytrace`` stream for the
        material (:func:`sintercal.io.seeds.job_seed`).
    """
    cfg = {**RAYTRACE_DEFAULTS, **(raytrace_cfg or {})}
    material = case.material["name"]
    return trace_spec(case, cfg, job_seed(root_seed, material, "raytrace"), cfg["table_points"])


def sweep_spec(spec: dict) -> pd.DataFrame:
    """Sweep e_abs(r) of a :func:`trace_spec` over the optics' overlap grid: a DataFrame with
    :data:`SWEEP_COLUMNS` and the settings in ``attrs``."""
    from sintercal.optics import DoubletOptics, sweep_absorption

    s, seed = spec["settings"], spec["seed"]
    optics = DoubletOptics.from_material(spec["material"])
    sw = sweep_absorption(optics, None, s["n_rays"], int(seed), s["method"], s["sampling"],
                          check_convergence=s["check_convergence"])
    table = pd.DataFrame({k: np.asarray(getattr(sw, k), dtype=float) for k in SWEEP_COLUMNS})
    table.attrs.update(n_rays=s["n_rays"], method=s["method"], sampling=s["sampling"],
                       seed=int(seed), converged=bool(sw.converged),
                       miss_overlap_ratio=float(optics.miss_overlap_ratio),
                       material=str(spec["material"]["name"]),
                       source="sintercal.optics.sweep_absorption", trace_key=trace_key(spec),
                       trace_spec=json.dumps(spec, sort_keys=True))
    return table


def optics_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the tracer's source files: a cached trace made by other tracer
    code is traced again, whatever its spec."""
    from importlib import resources

    digest = hashlib.sha256()
    folder = resources.files("sintercal").joinpath("optics")
    for name in sorted(f.name for f in folder.iterdir() if f.name.endswith(".py")):
        digest.update(name.encode() + folder.joinpath(name).read_bytes())
    return digest.hexdigest()[:16]


def traced_sweep(spec: dict) -> pd.DataFrame:
    """The sweep of a :func:`trace_spec` from the cache (``raytrace.h5`` beside
    :func:`cache_path`, written by the same tracer source), else traced and cached.

    The trace is deterministic given its spec, so a cached one is bit-identical to a new one;
    entries are written to a temporary file and renamed into place (concurrent jobs never read
    half a file). A cache that cannot be written is reported and the trace used from memory.
    """
    path = cache_path(spec).with_name("raytrace.h5")
    text = json.dumps(spec, sort_keys=True)
    fingerprint = optics_fingerprint()
    if path.exists():
        try:
            with h5py.File(path, "r") as f:
                same = (f.attrs.get("trace_spec") == text and f.attrs.get("optics_source") == fingerprint)
            if same:
                log.info("%s: absorption trace from the cache %s", spec["material"]["name"], path)
                sweep = read_raytrace(path)
                sweep.attrs.pop("optics_source", None)
                sweep.attrs.pop("unit_system", None)
                return sweep
        except (OSError, KeyError) as exc:
            log.warning("%s: unreadable cached trace (%s); tracing again", path, exc)
    log.info("%s: tracing the absorption with %d rays (%s, %s), once per tracer setting; cached in %s",
             spec["material"]["name"], spec["settings"]["n_rays"], spec["settings"]["method"],
             spec["settings"]["sampling"], path)
    sweep = sweep_spec(spec)
    _write_cache_entry(path, lambda tmp: write_raytrace(tmp, None, sweep), {"optics_source": fingerprint})
    return sweep


def _write_cache_entry(path: Path, write, attrs: dict) -> bool:
    """Write one cache file whole: ``write(tmp)`` into a temporary file beside ``path``, add
    ``attrs``, rename it into place. Returns False (and says so) when the cache cannot be
    written; no temporary is left either way."""
    def whole(tmp):
        write(tmp)
        with h5py.File(tmp, "a") as f:
            f.attrs.update(attrs)

    try:
        write_atomically(path, whole)
    except OSError as exc:
        log.warning("cannot write the absorption cache %s (%s); set SINTERCAL_CACHE to a writable "
                    "directory", path, exc)
        return False
    return True


def write_raytrace(h5_path, csv_path, table: pd.DataFrame) -> None:
    """Write the sweep as HDF5 (one dataset per column, units as attributes) and CSV (none for
    ``csv_path=None``)."""
    with h5py.File(h5_path, "w") as f:
        f.attrs.update(dict(table.attrs), unit_system="SI")
        for col in table.columns:
            f.create_dataset(col, data=table[col].to_numpy()).attrs["unit"] = SWEEP_UNITS.get(col, "-")
    if csv_path is not None:
        write_csv(table, csv_path)


def read_raytrace(path) -> pd.DataFrame:
    """Read ``raytrace.h5`` (attributes in ``DataFrame.attrs``)."""
    with h5py.File(path, "r") as f:
        table = pd.DataFrame({k: f[k][()] for k in SWEEP_COLUMNS})
        table.attrs.update({k: (v.item() if isinstance(v, np.generic) else v)
                            for k, v in f.attrs.items()})
    return table


def constant_absorption(case: Case, r_min: float, n_points: int):
    """The absorption table of a case whose engine does not take the traced curve
    (:func:`sintercal.config.uses_traced_absorption` false), for the record of what it used.

    Parameters
    ----------
    case : Case
        A loaded case.
    r_min : float
        The smallest traced overlap ratio r = delta/(2R) [-] (the table spans [r_min, 1]).
    n_points : int
        Points of the uniform grid.

    Returns
    -------
    table : tuple
        ``(r_grid, e1, e2)`` [-]: the case's constants for a constant source, zeros without laser.
    source : str
    """
    r = np.linspace(float(r_min), 1.0, int(n_points))
    if has_laser(case):
        src = case.absorption
        return ((r, np.full_like(r, float(src.particle1)), np.full_like(r, float(src.particle2))),
                "case absorption block (constant)")
    return (r, np.zeros_like(r), np.zeros_like(r)), "no laser"


def fit_sweep(sweep: pd.DataFrame, n_points: int):
    """``(fit, table, source)``: the traced curve fitted with
    :func:`sintercal.optics.fit_absorption_curve` and tabulated on ``n_points`` (for a case that
    uses the trace)."""
    from sintercal.optics import fit_absorption_curve

    meta = {k: sweep.attrs[k] for k in ("n_rays", "method", "sampling", "seed", "material")}
    fit = fit_absorption_curve(sweep["overlap_ratio"], sweep["e_abs_particle1"],
                               sweep["e_abs_particle2"], float(sweep.attrs["miss_overlap_ratio"]),
                               std_error=sweep["std_error"], meta=meta)
    return fit, fit.tabulate(int(n_points)), "sintercal.optics.fit_absorption_curve"


def write_absorption(h5_path, csv_path, fit, table, source: str) -> None:
    """Write the fit (optics layout) or, without a fit, just ``/table``; and the table as CSV."""
    r, e1, e2 = _write_absorption_h5(h5_path, fit, table, source)
    write_csv(pd.DataFrame({"overlap_ratio": r, "e_abs_particle1": e1, "e_abs_particle2": e2}),
              csv_path)


def _write_absorption_h5(h5_path, fit, table, source: str):
    r, e1, e2 = (np.asarray(a, dtype=float) for a in table)
    if fit is not None:
        from sintercal.optics.io import write_hdf5

        write_hdf5(h5_path, fit, (r, e1, e2))
        with h5py.File(h5_path, "a") as f:
            f.attrs.update(source=source, unit_system="SI")
    else:
        with h5py.File(h5_path, "w") as f:
            write_table_group(f, (r, e1, e2), source)
    return r, e1, e2


def write_table_group(group, table, source: str) -> None:
    """An absorption table without a fit (:func:`constant_absorption`) into an open HDF5 group:
    ``table/overlap_ratio, e_abs_particle1, e_abs_particle2`` (units "1") and the group's
    ``source`` and ``unit_system`` attributes (the layout of an ``absorption_fit.h5``)."""
    t = group.create_group("table")
    for name, values in zip(("overlap_ratio", "e_abs_particle1", "e_abs_particle2"), table):
        t.create_dataset(name, data=np.asarray(values, dtype=float)).attrs["units"] = "1"
    group.attrs.update(source=source, unit_system="SI")


def read_table(path, group: str = "/"):
    """``(r0, dr, e1, e2)`` from the ``table`` under ``group`` of an ``absorption_fit.h5`` (what the
    engine interpolates); ``group="absorption_fit"`` reads the copy in a ``calibration.h5``.

    Raises
    ------
    InputError
        If the file cannot be read as such a table (naming it), or its grid is not uniform (the
        engine needs r = r0 + k dr).
    """
    if not Path(path).is_file():
        raise InputError(f"{path}: file not found (an absorption table: an absorption_fit.h5 or a "
                         f"calibration.h5)")
    try:
        with h5py.File(path, "r") as f:
            t = {k: f[group]["table"][k][()] for k in ("overlap_ratio", "e_abs_particle1", "e_abs_particle2")}
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: not a readable absorption table ({exc})") from None
    return _engine_table(t["overlap_ratio"], t["e_abs_particle1"], t["e_abs_particle2"], path)


def table_material(path, group: str = "/") -> str | None:
    """The material an absorption table was traced for (the fit's ``meta_material`` attribute
    under ``group``), or ``None`` for a table without a fit (constants) or a file that does not say."""
    with h5py.File(path, "r") as f:
        fit = f[group].get("fit")
        value = None if fit is None else fit.attrs.get("meta_material")
    return None if value is None else str(value.decode() if isinstance(value, bytes) else value)


def _engine_table(r, e1, e2, where):
    r = np.asarray(r, dtype=float)
    dr = np.diff(r)
    if r.size < 2 or not np.allclose(dr, dr[0], rtol=1e-9, atol=1e-12):
        raise InputError(f"{where}: /table/overlap_ratio is not uniform (engine needs r0 + k dr)")
    return float(r[0]), float(dr[0]), np.ascontiguousarray(e1, dtype=float), np.ascontiguousarray(e2, dtype=float)


def engine_absorption(case: Case, path):
    """``(r0, dr, e1, e2)`` from ``path`` for :func:`sintercal.engine.build_scene`, or ``None``
    for a case that does not use the traced table (the engine takes its constants or zeros)."""
    return read_table(path) if uses_traced_absorption(case) else None


def cache_dir() -> Path:
    """Root of sintercal's cache: ``$SINTERCAL_CACHE``, else ``$XDG_CACHE_HOME/sintercal``, else
    ``~/.cache/sintercal``."""
    if os.environ.get("SINTERCAL_CACHE"):
        return Path(os.environ["SINTERCAL_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "sintercal"


def cache_path(spec: dict) -> Path:
    """Cached ``absorption_fit.h5`` of a :func:`trace_spec`: ``absorption/<material>/<trace_key>/``
    under :func:`cache_dir` (the layout of the pipeline's ``results/materials/``)."""
    return cache_dir() / "absorption" / str(spec["material"]["name"]) / trace_key(spec) / "absorption_fit.h5"


def absorption_table(case: Case, raytrace_cfg: dict | None = None, root_seed: int = DEFAULT_ROOT_SEED):
    """The case's engine table ``(r0, dr, e1, e2)``, traced and fitted once per spec and then cached.

    Parameters
    ----------
    case : Case
        A loaded case.
    raytrace_cfg, root_seed
        As for :func:`case_trace_spec` (default: the default pipeline's settings, so that the
        command line and a default run use the same curve).

    Returns
    -------
    tuple or None
        ``(r0, dr, e1, e2)`` for :func:`sintercal.engine.build_scene`; ``None`` for a case that
        does not use the traced table (:func:`sintercal.config.uses_traced_absorption`).

    Notes
    -----
    The entry is the file the pipeline's ``absorption`` job writes, keyed by the SHA-256 of the
    spec (stored in its ``trace_spec`` attribute and compared on reading). It is written to a
    temporary file in the same directory and renamed into place, so that concurrent runs never
    read half a file (two that miss at once both trace and the last rename wins; both tables are
    bit-identical). An unreadable or mismatching entry is traced again; a cache that cannot be
    written is reported and the table used from memory.
    """
    if not uses_traced_absorption(case):
        return None
    spec = case_trace_spec(case, raytrace_cfg, root_seed)
    path = cache_path(spec)
    text = json.dumps(spec, sort_keys=True)
    if path.exists():
        try:
            with h5py.File(path, "r") as f:
                stored = f.attrs.get("trace_spec")
                same_tracer = f.attrs.get("optics_source") == optics_fingerprint()
            if stored == text and same_tracer:
                return read_table(path)
            log.warning("%s: cached table has another trace spec; tracing again", path)
        except (OSError, InputError) as exc:
            log.warning("%s: unreadable cached table (%s); tracing again", path, exc)
    log.info("%s: no cached absorption table of %s for this tracer setting; fitting one (cached in %s)",
             case.name, spec["material"]["name"], path)
    sweep = traced_sweep(spec)
    fit, table, source = fit_sweep(sweep, spec["table_points"])
    written = _write_cache_entry(path, lambda tmp: _write_absorption_h5(tmp, fit, table, source),
                                 {"trace_spec": text, "optics_source": optics_fingerprint()})
    if not written:
        return _engine_table(*table, f"absorption fit of {spec['material']['name']}")
    return read_table(path)
