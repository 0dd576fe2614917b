"""Compile the engine and tracer kernels once so parallel jobs only read numba's cache."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

import time  # noqa: E402

from sintercal.io.warm import warm_kernels  # noqa: E402

t0 = time.perf_counter()
done = warm_kernels(smk.input.cases)
with open(smk.output[0], "w") as f:
    f.write("\n".join(done) + "\n")
log.info("kernels compiled/loaded in %.1f s: %s", time.perf_counter() - t0, ", ".join(done))
