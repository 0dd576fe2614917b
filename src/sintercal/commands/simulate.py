"""``sintercal simulate``: run one parameter set or a batch of a case and write the curves as CSV.

Everything that can be checked without simulating is checked first (the output directory, the
parameter names, the batch file's columns and values), so that a mistake is reported at once and
not after the absorption trace or the kernels' compilation.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..config import Case
from ..errors import InputError, SintercalError
from . import check_output

log = logging.getLogger("sintercal.simulate")
#: posterior draws run from a posterior.nc when --draws is not given
DEFAULT_DRAWS = 100

#: Meaning of :attr:`sintercal.engine.SimulationResult.status` codes, for the failure message.
STATUS_TEXT = {1: "non-finite state", 2: "too many adaptive steps", 3: "step-size underflow",
               4: "centres crossed"}
#: Most rows of a --params-csv batch: every row is a full simulation written at the engine's output
#: times (2 000 rows: ~25 s and ~85 MB of CSV on two cores; 10 000 rows: gigabytes). Split larger batches.
MAX_BATCH_ROWS = 5_000
#: Stands in for the traced table while the parameter values are checked (never simulated).
UNTRACED = (0.0, 1.0, np.full(2, np.nan), np.full(2, np.nan))


def register(sub) -> None:
    from ..engine.laws import CONTACT_LAWS

    p = sub.add_parser("simulate", help="simulate a case for one or more parameter sets",
                       description="Simulate a case's particle pair; in a single run, parameters not given "
                                   "take their 'default' (or the centre of their box); a batch must give "
                                   "every one. Other values are the case's fixed values. "
                                   "A case with a ray-traced absorption uses its material's table, traced "
                                   "and fitted once per tracer setting and cached (docs/optics.md).")
    p.add_argument("case", help="case YAML file (config/cases/*.yaml)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a calibratable parameter of the case, SI units (repeatable); with --params-csv "
                        "it sets that parameter for every row, and must not also be a column; it must lie "
                        "in the case's box (lower, upper) unless --allow-outside-box")
    p.add_argument("--params-csv", metavar="FILE",
                   help="batch: one row per sample and a column for every calibratable parameter of the "
                        "case not given by --param, named as the parameter or with its unit suffix "
                        "(SI units); the pipeline's results/<case>/samples.csv is accepted, its other "
                        "columns are ignored; the output's 'sample' column is the row's index from 0; at "
                        f"most {MAX_BATCH_ROWS} rows (split larger batches)")
    p.add_argument("--from", dest="from_file", metavar="FILE",
                   help="a calibrated parameter set: a results/<case>/posterior_summary.csv (one run at "
                        "--stat; its 12 significant digits), its calibration.h5 (the same at full "
                        "precision), or a results/<case>/posterior.nc (--draws equal-weight posterior "
                        "draws); --param still overrides single values")
    p.add_argument("--stat", choices=["q50", "mean", "best", "q05", "q95"], default="q50",
                   help="with a posterior_summary.csv: which column to run (default q50, the marginal "
                        "medians; 'best' is the best sample, whose curve is predictive.csv's 'best')")
    p.add_argument("--draws", type=int, default=None, metavar="N",
                   help="with a posterior.nc: the number of equal-weight posterior draws to run, evenly spaced "
                        "through the file (default 100)")
    p.add_argument("--absorption", metavar="FILE",
                   help="the absorption table to use (an absorption_fit.h5, e.g. the one a pipeline run "
                        "wrote under results/materials/): a run's curves again, with the table that run "
                        "traced under its own ray settings; default: with --from a calibration.h5, the "
                        "table stored in it (the one its run used), otherwise traced with the default "
                        "settings and cached; a table traced for another material is refused")
    p.add_argument("--allow-outside-box", action="store_true",
                   help="simulate values outside the case's box (lower, upper of its parameters); still "
                        "refused: values outside a parameter's physical range (e.g. emissivity > 1)")
    p.add_argument("--law", choices=sorted(CONTACT_LAWS),
                   help="override the case's contact law")
    p.add_argument("--out", required=True, help="output CSV (its directory must exist)")
    p.set_defaults(func=run)


def _parse_params(items: list[str]) -> dict:
    values = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise InputError(f"--param expects NAME=VALUE, got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--param {name}: {text!r} is not a number") from None
        if not math.isfinite(value):
            raise InputError(f"--param {name}: value must be finite, got {text!r}")
        if name in values:
            raise InputError(f"--param {name} given twice")
        values[name] = value
    return values


def _check_box(case: Case, values: dict, source: dict) -> None:
    """Refuse values outside the case's box, naming the parameter, the box and the case file.

    ``source`` names where each value came from (``--param``, ``--params-csv FILE``).
    """
    for i, par in enumerate(case.parameters):
        if par.name not in values:
            continue
        arr = np.atleast_1d(np.asarray(values[par.name], dtype=float))
        outside = np.flatnonzero((arr < par.lower) | (arr > par.upper))
        if outside.size:
            k = int(outside[0])
            row = f" (data row {k + 1})" if arr.size > 1 else ""
            raise InputError(f"{source[par.name]}: {par.name} = {float(arr[k])!r}{row} lies outside the case's box "
                             f"[{par.lower!r}, {par.upper!r}] {par.unit} ({case.source_file}, key "
                             f"'parameters.{i}'); the model is checked only there: pass --allow-outside-box "
                             "to simulate it anyway")


def _read_params_csv(path: str, case: Case, given: dict) -> tuple[dict, int]:
    """Columns of ``path`` for the case's parameters not in ``given`` (float arrays) and the row count."""
    try:
        frame = pd.read_csv(path)
    except (FileNotFoundError, IsADirectoryError, pd.errors.ParserError, pd.errors.EmptyDataError,
            UnicodeDecodeError) as exc:
        raise InputError(f"--params-csv {path}: {exc}") from None
    if frame.empty:
        raise InputError(f"--params-csv {path}: no rows (only a header); expected one row per sample")
    if len(frame) > MAX_BATCH_ROWS:
        raise InputError(f"--params-csv {path}: {len(frame)} rows, more than {MAX_BATCH_ROWS}; split the batch "
                         "into several files (each row is a full simulation in the output)")
    params = case.parameters
    names = [p.name for p in params]
    from ..calibration.summary import column_name

    header = next(csv.reader([Path(path).read_text().splitlines()[0]]))
    twice = sorted({c for c in header if header.count(c) > 1})
    if twice:  # pandas would keep the first and rename the others, which are then ignored
        raise InputError(f"--params-csv {path}: column(s) {twice} given more than once; give each once")
    columns = {}
    for p in params:
        # the pipeline's samples.csv names its columns with a unit suffix
        found = [c for c in (p.name, column_name(p.name, p.unit)) if c in frame.columns]
        if len(found) > 1:
            raise InputError(f"--params-csv {path}: parameter {p.name!r} given twice, as columns {found}; "
                             f"give it once")
        if found:
            columns[p.name] = found[0]
    both = sorted(set(columns) & set(given))
    if both:
        raise InputError(f"--params-csv {path}: {both} given both as column(s) and as --param; give each "
                         f"parameter once")
    missing = [n for n in names if n not in columns and n not in given]
    if missing:
        by_name = {p.name: p for p in params}
        near = [f"{c!r} is no spelling of {n!r} (give {n!r} or {column_name(n, by_name[n].unit)!r})"
                for n in missing for c in frame.columns if str(c).startswith(n + "_")]
        raise InputError(f"--params-csv {path}: missing column(s) {missing} for case {case.name!r} "
                         f"(it calibrates {names}); add them, or set them for every row with --param NAME=VALUE"
                         + ("; " + "; ".join(near) if near else ""))
    ignored = sorted(set(frame.columns) - set(columns.values()))
    if ignored:
        log.info("--params-csv %s: ignoring column(s) %s (not parameters of case %s)", path, ignored, case.name)
    values = {}
    for name, col in columns.items():
        try:
            arr = frame[col].to_numpy(dtype=float)
        except (ValueError, TypeError):
            raise InputError(f"--params-csv {path}: column {col!r} is not numeric") from None
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InputError(f"--params-csv {path}: column {col!r} has a missing or non-finite value in data "
                             f"row {int(bad[0]) + 1}")
        values[name] = arr
    return values, len(frame)


def draw_indices(n: int, k: int) -> np.ndarray:
    """``k`` of ``n`` equal-weight draws, evenly spaced from the first to the last.

    posterior.nc's draws are a systematic resample of the pooled samples, in the samples' order, so
    neighbouring draws repeat one sample: the first k would cover a few samples only, while evenly
    spaced ones are one draw from each of k equal strata of the posterior.
    """
    return np.rint(np.linspace(0, n - 1, k)).astype(np.int64) if k > 1 else np.array([n // 2] * k, dtype=np.int64)


def _same_parameters(path: str, found, case: Case) -> None:
    """A calibrated set must be of this case's parameters, no fewer and no more: another case's
    file that shares some names would run with its values for those and drop the rest."""
    names = {p.name for p in case.parameters}
    found = {str(n) for n in found}
    if found != names:
        missing, extra = sorted(names - found), sorted(found - names)
        raise InputError(f"--from {path}: the file is of another case than {case.name!r}"
                         + (f"; it lacks {missing}" if missing else "")
                         + (f"; it calibrates {extra}, which {case.name!r} does not" if extra else ""))


def _read_calibrated(path: str, case: Case, stat: str, draws: int | None) -> tuple[dict, int]:
    """Parameter values of a calibrated case: a ``posterior_summary.csv`` column or a
    ``calibration.h5``'s ``posterior/<stat>`` (one set), or ``draws`` equal-weight draws of a
    ``posterior.nc``'s posterior group, evenly spaced through it (:func:`draw_indices`; all of
    them where it holds no more; None: :data:`DEFAULT_DRAWS`). ``draws`` is not read for the
    other formats."""
    names = [p.name for p in case.parameters]
    if path.endswith(".csv"):
        try:
            frame = pd.read_csv(path)
        except (FileNotFoundError, IsADirectoryError, pd.errors.ParserError, pd.errors.EmptyDataError,
                UnicodeDecodeError) as exc:
            raise InputError(f"--from {path}: {exc}") from None
        if "parameter" not in frame.columns or stat not in frame.columns:
            raise InputError(f"--from {path}: not a posterior_summary.csv (needs the columns 'parameter' "
                             f"and {stat!r})")
        by = frame.set_index("parameter")[stat]
        _same_parameters(path, by.index, case)
        return {n: float(by[n]) for n in names}, 1
    if path.endswith(".nc"):
        draws = DEFAULT_DRAWS if draws is None else draws
        if draws < 1:
            raise InputError(f"--draws must be at least 1, got {draws}")
        import xarray as xr

        try:
            post = xr.open_dataset(path, group="posterior", engine="h5netcdf")
        except (FileNotFoundError, OSError, ValueError) as exc:
            raise InputError(f"--from {path}: cannot read its posterior group ({exc})") from None
        with post:
            # one variable per calibrated parameter, and sigma_<series> per noise model (io.netcdf)
            _same_parameters(path, [v for v in post.data_vars if not str(v).startswith("sigma_")], case)
            values = {n: np.asarray(post[n].values, dtype=float).ravel() for n in names}
        total = len(next(iter(values.values())))
        if draws < total:
            values = {n: v[draw_indices(total, draws)] for n, v in values.items()}
        elif draws > total:
            log.warning("--draws %d: %s holds %d posterior draws; running all of them", draws, path, total)
        return values, len(next(iter(values.values())))
    if path.endswith(".h5"):
        import h5py

        try:
            with h5py.File(path, "r") as f:
                ds = f[f"posterior/{stat}"]
                by = dict(zip([str(n) for n in ds.attrs["names"]], np.asarray(ds[()], dtype=float)))
                recorded = str(f.attrs.get("case", "")) or None
        except (FileNotFoundError, OSError, KeyError) as exc:
            raise InputError(f"--from {path}: not a calibration.h5 with posterior/{stat} ({exc})") from None
        if recorded is not None and recorded != case.name:
            raise InputError(f"--from {path}: a calibration of case {recorded!r}, not of {case.name!r} "
                             f"(its parameters and absorption table belong to that case)")
        _same_parameters(path, by, case)
        return {n: float(by[n]) for n in names}, 1
    raise InputError(f"--from {path}: expected a posterior_summary.csv, a calibration.h5 or a posterior.nc")


def _read_table(path: str, case):
    """The ``(r0, dr, e1, e2)`` table of an ``absorption_fit.h5``, or a clear error (also for a
    table traced for another material than the case's)."""
    from ..io.absorption import read_table, table_material

    try:
        table = read_table(path)
    except InputError as exc:  # it names the file and what is wrong with it
        raise InputError(f"--absorption {exc}") from None
    traced_for, material = table_material(path), str(case.material["name"])
    if traced_for is not None and traced_for != material:
        raise InputError(f"--absorption {path}: traced for material {traced_for!r} (fit attribute "
                         f"meta_material), but case {case.name!r} is of material {material!r}")
    return table


def run(args: argparse.Namespace) -> int:
    from ..config import load_case, uses_traced_absorption
    from ..engine import build_scene, model_values, simulate
    from ..io.absorption import absorption_table

    inputs = (("case", args.case), ("--params-csv", args.params_csv), ("--from", args.from_file),
              ("--absorption", args.absorption))
    check_output("--out", args.out, inputs=inputs)
    check_output("--out", _parameters_path(args.out), inputs=inputs)  # the values beside the curves
    given = _parse_params(args.param)
    case = load_case(args.case)
    model_values(case, given)  # unknown names: refused now, before tracing or compiling
    traced = uses_traced_absorption(case)
    given_table = _read_table(args.absorption, case) if traced and args.absorption is not None else None
    batch = args.params_csv is not None
    values, n = dict(given), 1
    source = dict.fromkeys(given, "--param")
    if args.draws is not None and args.from_file is None:
        raise InputError(f"--draws {args.draws}: draws come from --from a posterior.nc; none is given")
    if args.draws is not None and not args.from_file.endswith(".nc"):
        raise InputError(f"--draws {args.draws}: draws come from a posterior.nc only; --from "
                         f"{args.from_file} gives one parameter set")
    if args.from_file is not None:
        if batch:
            raise InputError("give either --from or --params-csv, not both")
        calibrated, n = _read_calibrated(args.from_file, case, args.stat, args.draws)
        batch = args.from_file.endswith(".nc")
        for name, value in calibrated.items():
            if name not in given:  # --param overrides single values
                values[name], source[name] = value, f"--from {args.from_file}"
        if batch:
            values = {k: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for k, v in values.items()}
    elif batch:
        columns, n = _read_params_csv(args.params_csv, case, given)
        values.update(columns)
        source.update(dict.fromkeys(columns, f"--params-csv {args.params_csv}"))
    experiments = [e.name for e in case.experiments] or [None]
    # the values are checked against each scene before the material's table is traced (a first
    # run of a material traces for several seconds): the check does not depend on the table
    scenes = {exp: build_scene(case, experiment=exp, absorption=UNTRACED if traced else None) for exp in experiments}
    for exp, scene in scenes.items():
        scene.matrix(model_values(case, values, exp), n, law=args.law)  # physically impossible values: always refused
    if not args.allow_outside_box:
        _check_box(case, values, source)
    if traced:
        if given_table is not None:
            table = given_table
        elif args.from_file is not None and args.from_file.endswith(".h5"):
            # a calibration.h5 holds the table its run's engine used (its trace settings and seed)
            from ..io.absorption import read_table

            table = read_table(args.from_file, group="absorption_fit")
            log.info("absorption table: the one stored in %s", args.from_file)
        else:
            table = absorption_table(case)
        scenes = {exp: replace(scene, absorption=table) for exp, scene in scenes.items()}
    frames, failed = [], 0
    for exp, scene in scenes.items():
        start = time.perf_counter()
        res = simulate(scene, model_values(case, values, exp), n=n, law=args.law)
        steps = (f"up to {int(res.qs_steps.max())} adaptive steps" if res.fidelity == "quasistatic"
                 else f"{res.n_steps} steps of {res.dt:.3e} s")
        log.info("case %s%s: %d sample(s), %s, law %s: %.2f s", case.name,
                 f" ({exp})" if exp and len(experiments) > 1 else "", n, steps, res.law,
                 time.perf_counter() - start)
        for i in range(n):
            frame = pd.DataFrame({
                "time_s": res.times_s, "neck_ratio": res.neck_ratio[i],
                "temperature_p1_C": res.temperature_C[i, 0], "temperature_p2_C": res.temperature_C[i, 1]})
            if batch:
                frame.insert(0, "sample", i)
            if len(experiments) > 1:
                frame.insert(0, "experiment", exp)
            frames.append(frame)
        bad = np.flatnonzero(res.status)
        failed += bad.size
        if bad.size:
            log.warning("%d sample(s) failed (first: sample %d, %s); their rows are NaN", bad.size, bad[0],
                        STATUS_TEXT.get(int(res.status[bad[0]]), f"status {int(res.status[bad[0]])}"))
    if failed == n * len(experiments):
        raise SintercalError(f"case {case.name!r}: every sample failed (their curves are NaN); "
                             f"nothing written to {args.out}")
    pd.concat(frames, ignore_index=True).to_csv(args.out, index=False, float_format="%.17g")
    _write_parameters(args.out, case, values, n, batch)
    return 0


def _parameters_path(out: str | None) -> str | None:
    """``<out stem>.parameters.csv``, the file of the values beside an output ``out``."""
    if out is None:
        return None
    return out[:-4] + ".parameters.csv" if out.endswith(".csv") else out + ".parameters.csv"


def _write_parameters(out: str, case: Case, values: dict, n: int, batch: bool) -> None:
    """``<out stem>.parameters.csv`` beside the output: the values every sample ran with (the case's
    calibratable parameters; the others are the case's fixed values), one row per sample."""
    from ..calibration.summary import column_name

    frame = pd.DataFrame({column_name(p.name, p.unit): np.broadcast_to(
        np.asarray(values[p.name], dtype=float), (n,)) for p in case.parameters if p.name in values})
    frame.insert(0, "sample", np.arange(n))
    path = _parameters_path(out)
    frame.to_csv(path, index=False, float_format="%.17g")
    log.info("parameter values of the %d sample(s) written to %s", n, path)
