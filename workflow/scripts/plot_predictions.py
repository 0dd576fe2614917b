"""One case's predicted pairs' figure from its predictions.csv."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)

from sintercal.report.figures import predictions_figure  # noqa: E402

predictions_figure(smk.wildcards.case, smk.input[0], smk.output[0])
