"""Figures of one case."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.tables import read_csv  # noqa: E402
from sintercal.report import plot_absorption, plot_corner, plot_iterations, plot_predictive  # noqa: E402

case = load_case(smk.input.case)
names = [p["name"] for p in case["parameters"]]
log_scale = [p["name"] for p in case["parameters"] if p["scale"] == "log"]
plot_predictive(read_csv(smk.input.predictive), smk.output.predictive, title=case["name"])
plot_corner(read_csv(smk.input.samples), names, smk.output.corner, log_scale=log_scale)
plot_iterations(read_csv(smk.input.iterations), names, smk.output.iterations)
plot_absorption(read_csv(smk.input.raytrace), read_csv(smk.input.absorption),
                smk.output.absorption, title=case["name"])
