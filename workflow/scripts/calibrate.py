"""One case, locally: the whole filter in this process, then the case's tables."""
import logging

from sintercal.pipeline import calibrate_case, start_job, write_case_outputs

smk = snakemake  # noqa: F821 (injected by Snakemake)
# the terminal gets warnings and one progress line per iteration; the log file every line
start_job(smk.log[0], smk.threads, console_level=logging.WARNING)
p = smk.params
problem = calibrate_case(smk.input.case, smk.input.absorption, p.filter, p.max_iterations,
                         p.root_seed, p.store, p.temperature_observable)
write_case_outputs(*problem, dict(smk.output), workflow_config=dict(smk.config), seed=p.seed,
                   root_seed=p.root_seed, raytrace_path=smk.input.raytrace,
                   absorption_path=smk.input.absorption, table_points=p.table_points,
                   max_iterations=p.max_iterations)
