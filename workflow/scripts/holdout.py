"""One hold-out case: its held-out experiment predicted from the calibrated posterior."""
from sintercal.pipeline import predict_holdout, start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)
predict_holdout(smk.input.case, smk.input.samples, smk.input.absorption, smk.output.table,
                smk.params.temperature_observable, smk.params.seed)
