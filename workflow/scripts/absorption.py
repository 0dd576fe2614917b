"""Trace a material's doublet over the optics' overlap grid, fit the curve, tabulate it for the DEM."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk.log[0], smk.threads)

from sintercal.io.absorption import fit_sweep, traced_sweep, write_absorption, write_raytrace  # noqa: E402

spec = dict(smk.params.spec)
sweep = traced_sweep(spec)  # the machine's absorption cache holds it after a first run
write_raytrace(smk.output.raytrace, smk.output.raytrace_csv, sweep)
log.info("%s: traced %d overlap ratios with %d rays (%s), converged=%s", spec["material"]["name"],
         len(sweep), sweep.attrs["n_rays"], sweep.attrs["method"], sweep.attrs["converged"])
fit, table, source = fit_sweep(sweep, spec["table_points"])
write_absorption(smk.output.h5, smk.output.csv, fit, table, source)
log.info("%s: absorption fit rms %.3g, cv rms %.3g, max %.3g", spec["material"]["name"],
         fit.rms_error, fit.cv_rms_error, fit.max_abs_error)
