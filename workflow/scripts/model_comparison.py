"""Evidence, fit and hold-out RMSE of every case of the run, one row each."""
from sintercal.pipeline import start_job, write_model_comparison

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0])
write_model_comparison(smk.input.cases, smk.input.evidence, smk.input.predictive, smk.input.holdout,
                       smk.output[0])
