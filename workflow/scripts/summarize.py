"""Table 5 across cases."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

import pandas as pd  # noqa: E402

from sintercal.config import load_case  # noqa: E402
from sintercal.io.tables import read_csv, table5_rows, write_csv  # noqa: E402

frames = [table5_rows(load_case(c), read_csv(p))
          for c, p in zip(smk.input.cases, smk.input.posteriors)]
write_csv(pd.concat(frames, ignore_index=True), smk.output[0])
log.info("table 5: %d cases", len(frames))
