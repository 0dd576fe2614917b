"""Trace the doublet of a case's material on the configured grid of r = delta/(2R)."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.absorption import trace_grid, write_raytrace  # noqa: E402
from sintercal.io.seeds import job_seed  # noqa: E402

case = load_case(smk.input.case)
table = trace_grid(case, smk.params.raytrace, job_seed(smk.params.seed, case["name"], "raytrace"))
write_raytrace(smk.output.h5, smk.output.csv, table)
log.info("traced %d overlap ratios, %d rays each", len(table["overlap_ratio"]), table.attrs["n_rays"])
