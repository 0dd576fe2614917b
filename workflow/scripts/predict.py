"""One case's pairs never measured, predicted from the calibrated posterior."""
from sintercal.pipeline import predict_new_pairs, start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)
predict_new_pairs(smk.input.case, smk.input.samples, smk.input.absorption, smk.output.table,
                  smk.params.temperature_observable, smk.params.seed)
