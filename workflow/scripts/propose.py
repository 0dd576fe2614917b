"""Fit the proposal to iteration i-1 and draw iteration i's samples."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.calibration import propose, read_records, write_record  # noqa: E402
from sintercal.config import load_case  # noqa: E402
from sintercal.io.model import settings_from_config, space_from_case  # noqa: E402

case = load_case(smk.input.case)
space = space_from_case(case)
(previous,) = read_records(smk.input.analysed)
history = read_records(list(smk.input.history)) if smk.input.history else []
record = propose(space, settings_from_config(smk.params.filter), previous, history=history,
                 seed=smk.params.root_seed)
if record.iteration != int(smk.wildcards.iteration):
    raise ValueError(f"{smk.input.analysed}: holds iteration {previous.iteration}, expected "
                     f"{int(smk.wildcards.iteration) - 1}")
write_record(smk.output[0], record, space)
log.info("%s iteration %d: %d samples from a %d-component mixture", case["name"],
         record.iteration, record.n_samples, record.n_components)
