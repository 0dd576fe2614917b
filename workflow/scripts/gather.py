"""Merge an iteration's batch files into one record with its simulations."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

import numpy as np  # noqa: E402

from sintercal.calibration import read_records  # noqa: E402
from sintercal.config import load_case  # noqa: E402
from sintercal.io.batch import read_batches, write_gathered  # noqa: E402
from sintercal.io.model import space_from_case, to_simulations  # noqa: E402

case = load_case(smk.input.case)
(record,) = read_records(smk.input.samples)
samples, runs = read_batches(smk.input.batches)
if not np.array_equal(samples, record.samples):
    raise ValueError(f"{smk.input.batches[0]}: batch parameters differ from {smk.input.samples}")
record.simulations = to_simulations(case, runs)
write_gathered(smk.output[0], record, space_from_case(case), runs)
log.info("%s iteration %d: gathered %d batches, %d samples", case["name"], record.iteration,
         len(smk.input.batches), record.n_samples)
