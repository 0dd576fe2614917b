"""One hold-out case's figure from its holdout.csv."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)

from sintercal.report.figures import holdout_figure  # noqa: E402

holdout_figure(smk.wildcards.case, smk.input[0], smk.output[0])
