"""One-page summary across cases."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.io.tables import read_csv  # noqa: E402
from sintercal.report import plot_summary  # noqa: E402

plot_summary({c: read_csv(p) for c, p in zip(smk.params.cases, smk.input.posteriors)},
             {c: read_csv(p) for c, p in zip(smk.params.cases, smk.input.predictive)},
             smk.output[0])
