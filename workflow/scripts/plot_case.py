"""One case's figures from its tables."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)

from sintercal.report.figures import case_figures  # noqa: E402

i = smk.input
case_figures(i.case, i.predictive, i.samples, i.iterations, i.h5, i.raytrace_csv, dict(smk.output))
