"""Table 5 across cases and each parameter against E_in (their figures: rule plot_summary)."""
from sintercal.pipeline import start_job

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk.log[0], smk.threads)

import pandas as pd  # noqa: E402

from sintercal.config import load_case  # noqa: E402
from sintercal.io.tables import parameters_vs_energy, read_csv, table5_rows, write_csv  # noqa: E402

posteriors = [read_csv(p) for p in smk.input.posteriors]
loaded = {name: load_case(c) for name, c in zip(smk.params.cases, smk.input.cases)}
frames = [table5_rows(case, post, read_csv(e), read_csv(r))
          for case, post, e, r in zip(loaded.values(), posteriors, smk.input.energy, smk.input.rmse)]
table5 = pd.concat(frames, ignore_index=True)
write_csv(table5, smk.output.table5)
log.info("table 5: %d cases", len(frames))
for case, g in table5[table5["series_flags"] != ""].groupby("case", sort=False):
    log.warning("%s: series failing their posterior-predictive checks: %s", case, g["series_flags"].iloc[0])
energy = parameters_vs_energy(table5, loaded)
write_csv(energy, smk.output.energy)
