"""The absorption table used by the DEM: the optics fit, or the raytrace grid until it exists."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.config import load_case  # noqa: E402
from sintercal.io.absorption import fit_absorption, read_raytrace, write_absorption  # noqa: E402
from sintercal.io.seeds import job_seed  # noqa: E402

case = load_case(smk.input.case)
table = fit_absorption(case, read_raytrace(smk.input.raytrace), smk.params.raytrace,
                       job_seed(smk.params.seed, case["name"], "raytrace"))
write_absorption(smk.output.h5, smk.output.csv, table)
log.info("absorption table of %s from %s", case["name"], table.attrs["source"])
