"""Compile one group of kernels (numba's on-disk cache) so that parallel jobs only read the cache."""
from pathlib import Path

from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk.log[0], smk.threads)

import time  # noqa: E402

from sintercal.engine.warm import warm_kernels  # noqa: E402

t0 = time.perf_counter()
# the run's cases give the scenes to compile with; they are no input of this job (the kernels
# depend on the group's laws, smk.params.laws, not on a case's values)
cases = [Path(smk.config["case_dir"]) / f"{name}.yaml" for name in smk.config["cases"]]
done = warm_kernels(cases, groups=[smk.wildcards.kernels])
with open(smk.output[0], "w") as f:
    f.write(f"laws: {', '.join(smk.params.laws) or 'none'}\n" + "\n".join(done) + "\n")
log.info("%s kernels compiled/loaded in %.1f s: %s", smk.wildcards.kernels,
         time.perf_counter() - t0, ", ".join(done))
