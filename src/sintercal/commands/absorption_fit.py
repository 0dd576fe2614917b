"""``sintercal absorption-fit``: sweep e_abs(δ/2R) for a material, fit it, store HDF5/CSV/PNG."""

from __future__ import annotations

import logging

from ..errors import InputError
from . import check_output, plain
from .raytrace import add_optics_arguments

log = logging.getLogger(__name__)


def run(args) -> int:
    from ..config.loader import load_material
    from ..optics.fit import absorption_fit_for_material
    from ..optics.io import curve_table, plot_fit, write_csv, write_hdf5
    from ..optics.table6 import table6_comparison

    # every output checked before the trace (seconds to minutes): a mistyped name is reported at once
    for option, path, suffixes in (("--out-h5", args.out_h5, (".h5", ".hdf5")), ("--out-csv", args.out_csv, (".csv",)),
                                   ("--plot", args.plot, (".png", ".pdf", ".svg")),
                                   ("--table6-csv", args.table6_csv, (".csv",))):
        check_output(option, path, suffixes)
    if not any((args.out_h5, args.out_csv, args.plot, args.table6_csv)):
        raise InputError("nothing to write: give --out-h5, --out-csv, --plot or --table6-csv (the sweep "
                         "takes seconds to minutes and its result would be lost)")
    if args.table_points < 2:  # refused now, not after the sweep
        raise InputError(f"--table-points must be an integer >= 2, got {args.table_points}")
    material = load_material(args.material)
    fit = absorption_fit_for_material(material, n_rays=args.rays, seed=args.seed, method=args.method,
                                      angle_deg=args.angle, sampling=args.sampling)
    table = fit.tabulate(args.table_points)
    if args.out_h5:
        write_hdf5(args.out_h5, fit, table)
    if args.out_csv:
        write_csv(args.out_csv, curve_table(fit))
    if args.plot:
        plot_fit(args.plot, fit)
    if args.table6_csv:
        write_csv(args.table6_csv, table6_comparison(fit))
    log.info("%s: knots %s, degrees %s, RMS %.2e (LOO %.2e), max change on doubling %.4f",
             material["name"], fit.breakpoints.round(3).tolist(), fit.degrees.tolist(), fit.rms_error, fit.cv_rms_error,
             fit.meta["max_change_on_doubling"])
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("absorption-fit", help="sweep and fit the absorbed fraction e_abs(δ/2R)",
                              description=plain(__doc__))
    add_optics_arguments(p, rays_default=10_000, sampling_default="sobol")
    p.add_argument("--out-h5", help="HDF5 with /curve, /fit and /table (.h5; its directory must exist)")
    p.add_argument("--out-csv", help="CSV of the traced curve, fit and residuals (its directory must exist)")
    p.add_argument("--plot", help="PNG (or .pdf, .svg) of curve + fit (its directory must exist)")
    p.add_argument("--table6-csv", help="CSV comparing the paper's Table 6 (meaningful for PS)")
    p.add_argument("--table-points", type=int, default=2001, help="points of the uniform r table")
    p.set_defaults(func=run)
