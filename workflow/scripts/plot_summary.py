"""The figures across cases from the cases' tables and parameters_vs_energy.csv."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)

from sintercal.report.figures import summary_figures  # noqa: E402

summary_figures(smk.params.cases, smk.input.posteriors, smk.input.predictive, smk.input.energy,
                smk.output.summary, smk.output.energy)
