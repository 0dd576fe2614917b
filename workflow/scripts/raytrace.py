"""Trace the doublet of a case's material over the optics' overlap grid."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.absorption import trace_sweep, write_raytrace  # noqa: E402
from sintercal.io.seeds import job_seed  # noqa: E402

case = load_case(smk.input.case)
sweep = trace_sweep(case, smk.params.raytrace, job_seed(smk.params.seed, case["name"], "raytrace"))
write_raytrace(smk.output.h5, smk.output.csv, sweep)
log.info("%s: traced %d overlap ratios with %d rays (%s), converged=%s", case["name"], len(sweep),
         sweep.attrs["n_rays"], sweep.attrs["method"], sweep.attrs["converged"])
