"""Fit the traced absorption curve and tabulate it on the uniform grid the DEM interpolates."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.absorption import fit_absorption, read_raytrace, write_absorption  # noqa: E402

case = load_case(smk.input.case)
fit, table, source = fit_absorption(case, read_raytrace(smk.input.raytrace),
                                    smk.params.table_points)
write_absorption(smk.output.h5, smk.output.csv, fit, table, source)
if fit is not None:
    log.info("%s: absorption fit rms %.3g, cv rms %.3g, max %.3g", case["name"], fit.rms_error,
             fit.cv_rms_error, fit.max_abs_error)
log.info("%s: absorption table from %s", case["name"], source)
