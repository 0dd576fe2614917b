"""Simulate rows [start, stop) of an iteration's samples."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.absorption import engine_absorption  # noqa: E402
from sintercal.io.batch import read_samples, write_batch  # noqa: E402
from sintercal.io.model import scenes, simulate_samples  # noqa: E402

case = load_case(smk.input.case)
iteration, all_samples = read_samples(smk.input.samples)
start, stop = smk.params.rows
rows = slice(start, stop)
samples = all_samples[rows]
runs = simulate_samples(case, samples, scenes(case, engine_absorption(case, smk.input.absorption)),
                        smk.params.temperature_observable)
write_batch(smk.output[0], case=case["name"], iteration=iteration, batch=int(smk.wildcards.batch),
            rows=rows, samples=samples, names=[p["name"] for p in case["parameters"]],
            units=[p["unit"] for p in case["parameters"]], runs=runs,
            temperature_mode=smk.params.temperature_observable)
for exp, run in runs.items():
    bad = int((run["status"] != 0).sum())
    log.info("%s iteration %d rows %d-%d: %.2f s%s", exp, iteration, start, stop - 1,
             run["wall_time_s"], f", {bad} failed samples" if bad else "")
