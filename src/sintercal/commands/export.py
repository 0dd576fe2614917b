"""``sintercal export mercurydpm``: a calibrated case as a MercuryDPM driver directory.

Reads the case's results (``posterior_summary.csv`` for the median, ``posterior.nc`` for the draws,
``calibration.h5`` for the absorption table) through the readers of ``sintercal simulate --from``,
checks the time step with our own engine and writes the drivers, their CMake entry, one parameter
file per experiment and a README (docs/export.md).
"""

from __future__ import annotations

import argparse
import logging
from importlib import resources
from pathlib import Path

import numpy as np

from ..config import Case
from ..errors import InputError
from .simulate import _read_calibrated, draw_indices

log = logging.getLogger("sintercal.export")

#: read at most this many draws of a posterior.nc (the pipeline writes a few thousand)
MAX_DRAWS = 1_000_000
#: the driver sources shipped with the package (sintercal/export/drivers/)
DRIVER_FILES = ("SintercalPair.cpp", "SintercalBed.cpp", "SintercalParameters.h", "SintercalSpecies.h", "CMakeLists.txt")


def register(sub) -> None:
    p = sub.add_parser("export", help="export a calibrated case to another DEM code",
                       description="Export a calibrated case to another DEM code (docs/export.md).")
    targets = p.add_subparsers(dest="target", required=True)
    m = targets.add_parser("mercurydpm", help="MercuryDPM drivers, CMake entry, parameter file and README",
                           description="Write a MercuryDPM driver directory for a calibrated case: the pair "
                                       "and bed drivers, their CMake entry, a parameter file with the "
                                       "posterior median and N posterior draws (one run per draw, chosen "
                                       "on the driver's command line) and a README. The time step of a "
                                       "mercurydpm_stable case is chosen and checked with our engine.")
    m.add_argument("results", help="the case's results directory (results/<case>)")
    m.add_argument("--out", required=True, help="output directory (created; files in it are overwritten)")
    m.add_argument("--case", help="case YAML (default: config/cases/<case>.yaml, <case> from calibration.h5 "
                                  "or the results directory's name)")
    m.add_argument("--draws", type=int, default=10, metavar="N",
                   help="posterior draws to export besides the median, evenly spaced through posterior.nc's "
                        "draws (default 10; 0: the median only)")
    m.add_argument("--absorption", metavar="FILE",
                   help="absorption_fit.h5 to use (default: the copy in the results' calibration.h5)")
    m.add_argument("--neck-tolerance", type=float, default=5e-4,
                   help="largest |d a/R| of the explicit law against the calibrated curve (default 5e-4)")
    m.add_argument("--temperature-tolerance", type=float, default=0.05,
                   help="largest |d T| [K] of the explicit law against the calibrated curve (default 0.05)")
    m.add_argument("--max-steps", type=float, default=2e7,
                   help="step budget of one run when choosing the time step (default 2e7)")
    m.set_defaults(func=run)


def _case_file(results: Path, given: str | None) -> tuple[Path, str | None]:
    """The case YAML and the case name recorded in ``calibration.h5`` (if there is one)."""
    recorded = None
    h5 = results / "calibration.h5"
    if h5.is_file():
        import h5py

        try:
            with h5py.File(h5, "r") as f:
                recorded = str(f.attrs.get("case", "")) or None
        except OSError as exc:
            raise InputError(f"{h5}: not a readable calibration.h5 ({exc}); rerun the case's calibration") from None
    if given:
        return Path(given), recorded
    name = recorded or results.resolve().name
    path = Path("config/cases") / f"{name}.yaml"
    if not path.is_file():
        raise InputError(f"{results}: no case file {path} (run from the project directory or pass --case)")
    return path, recorded


def _absorption(case: Case, results: Path, given: str | None):
    from ..config import uses_traced_absorption
    from ..io.absorption import read_table

    if not uses_traced_absorption(case):
        return None
    if given:
        return read_table(given)
    h5 = results / "calibration.h5"
    if not h5.is_file():
        raise InputError(f"{results}: no calibration.h5 with the absorption table; pass --absorption FILE "
                         "(the absorption_fit.h5 of the run)")
    return read_table(h5, group="absorption_fit")


def driver_sources() -> dict:
    """The shipped driver sources by file name."""
    base = resources.files("sintercal.export") / "drivers"
    return {name: (base / name).read_text() for name in DRIVER_FILES}


def run(args: argparse.Namespace) -> int:
    from ..config import load_case
    from ..engine import build_scene, model_values
    from ..export import mercurydpm as X
    from ..export.readme import readme_text

    results = Path(args.results)
    summary = results / "posterior_summary.csv"
    if not summary.is_file():
        raise InputError(f"{results}: no posterior_summary.csv (is it a calibrated case's results directory?)")
    if args.draws < 0:
        raise InputError(f"--draws must be >= 0, got {args.draws}")
    for option, value in (("--neck-tolerance", args.neck_tolerance),
                          ("--temperature-tolerance", args.temperature_tolerance)):
        if not value > 0:  # NaN too
            raise InputError(f"{option} must be > 0, got {value}")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out {args.out}: is a file; expected a directory (created if missing)")
    case_path, recorded = _case_file(results, args.case)
    case = load_case(case_path)
    if recorded and recorded != case.name:
        raise InputError(f"--case {case_path}: case {case.name!r}, but {results}/calibration.h5 is of "
                         f"case {recorded!r}")
    law = X.exportable_law(case)  # refused here, before anything is read or run
    values, _ = _read_calibrated(str(summary), case, "q50", 0)
    values = {k: np.atleast_1d(v) for k, v in values.items()}
    if args.draws:
        nc = results / "posterior.nc"
        if not nc.is_file():
            raise InputError(f"{results}: no posterior.nc for --draws {args.draws} (use --draws 0)")
        draws, n = _read_calibrated(str(nc), case, "q50", MAX_DRAWS)
        if n < args.draws:
            raise InputError(f"{nc}: only {n} posterior draws, --draws {args.draws} asked")
        picked = draw_indices(n, args.draws)
        values = {k: np.r_[values[k], draws[k][picked]] for k in values}
    else:
        picked = np.zeros(0, dtype=int)
    labels = ["posterior median (q50 of posterior_summary.csv)"] + [
        f"posterior draw {i} of {n} (posterior.nc)" for i in picked]
    table = _absorption(case, results, args.absorption)
    experiments = [e for e in case.experiments] or [None]
    scenes, checks, model = {}, {}, {}
    for exp in experiments:
        name = exp.name if exp else case.name
        scene = build_scene(case, experiment=exp.name if exp else None, absorption=table)
        mv = model_values(case, values, exp.name if exp else None)
        median = {k: float(np.asarray(v)[0]) for k, v in mv.items()}
        times = X.measured_times(exp) if exp and exp.data else {"neck_ratio": scene.times_s}
        check = X.check_time_step(scene, median, times, neck_tolerance=args.neck_tolerance,
                                  temperature_tolerance_K=args.temperature_tolerance, max_steps=args.max_steps)
        if check.checked:
            log.info("%s: dt = %.4g s (case dt / %d, %d steps): explicit law within |d a/R| %.3g and "
                     "|d T| %.3g K of the calibrated curve", name, check.dt, check.divisor, check.n_steps,
                     check.max_neck_error, check.max_temperature_error_K)
            scene = X.with_time_step(scene, check.dt,
                                     X.bracket_steps(X.all_times(times), check.dt, check.n_steps, X.UNIFORM_ROWS))
        scenes[name], checks[name], model[name] = scene, check, mv
    readme = readme_text(case, law, scenes, checks, args.draws)
    written = X.write_export(args.out, case=case, scenes=scenes, values=model, n_draws=args.draws,
                             labels=labels, checks=checks, driver_sources=driver_sources(), readme=readme)
    for path in written:
        log.info("wrote %s", path)
    return 0
