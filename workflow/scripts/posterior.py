"""Final outputs of one case: calibration.h5, iterations/posterior/predictive/samples CSVs."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.calibration import read_records  # noqa: E402
from sintercal.config import load_case  # noqa: E402
from sintercal.io.batch import read_wall_times  # noqa: E402
from sintercal.io.model import observations_from_case, settings_from_config, space_from_case  # noqa: E402
from sintercal.io.results import (correlation_table, pooled_posterior,  # noqa: E402
                                  predictive_table, rmse_table, write_calibration)
from sintercal.io.tables import (iterations_table, posterior_table, samples_table,  # noqa: E402
                                 write_csv)

case = load_case(smk.input.case)
space = space_from_case(case)
observations = observations_from_case(case)
records = read_records(list(smk.input.analysed))
pooled = pooled_posterior(space, records)
write_calibration(smk.output.h5, case=case, workflow_config=dict(smk.config), seed=smk.params.seed,
                  root_seed=smk.params.root_seed, space=space, observations=observations,
                  settings=settings_from_config(smk.params.filter), records=records,
                  pooled=pooled, raytrace_path=smk.input.raytrace,
                  absorption_path=smk.input.absorption)
write_csv(iterations_table(records, space, read_wall_times(smk.input.simulated)),
          smk.output.iterations)
write_csv(posterior_table(space, records[-1].posterior), smk.output.posterior)
write_csv(samples_table(space, records, pooled["weights"]), smk.output.samples)
predictive = predictive_table(observations, pooled)
write_csv(predictive, smk.output.predictive)
write_csv(correlation_table(space, pooled), smk.output.correlation)
rmse = rmse_table(predictive)
write_csv(rmse, smk.output.rmse)
for row in rmse.itertuples():
    log.info("%s %s: RMSE posterior median %.4g %s, best sample %.4g %s", row.dataset,
             row.observable, row.rmse_q50, row.unit, row.rmse_best, row.unit)
