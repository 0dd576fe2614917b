"""One case, split run: its analysed iterations as the store, then the case's tables."""
from sintercal.pipeline import start_job, store_from_steps, write_case_outputs

smk = snakemake  # noqa: F821 (injected by Snakemake)
start_job(smk.log[0], smk.threads)
p = smk.params
problem = store_from_steps(smk.input.case, p.filter, p.root_seed, smk.input.analysed, p.store,
                           smk.input.absorption, p.temperature_observable)
write_case_outputs(*problem, dict(smk.output), workflow_config=dict(smk.config), seed=p.seed,
                   root_seed=p.root_seed, raytrace_path=smk.input.raytrace,
                   absorption_path=smk.input.absorption, table_points=p.table_points,
                   max_iterations=p.max_iterations)
