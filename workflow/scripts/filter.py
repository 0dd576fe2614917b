"""Analyse one simulated iteration (sigma for the ESS target, weights, pooled posterior)."""
from sintercal.io.job import start_job  # imports nothing numerical: pins BLAS threads first

smk = snakemake  # noqa: F821 (injected by Snakemake)
log = start_job(smk)

from sintercal.calibration import analyse, read_records, write_record  # noqa: E402
from sintercal.config import load_case  # noqa: E402
from sintercal.io.model import observations_from_case, settings_from_config, space_from_case  # noqa: E402

case = load_case(smk.input.case)
space = space_from_case(case)
(record,) = read_records(smk.input.simulated)
history = read_records(list(smk.input.history)) if smk.input.history else []
done = analyse(space, observations_from_case(case), settings_from_config(smk.params.filter),
               record, history=history)
write_record(smk.output[0], done, space)
log.info("case %s iteration %d: N=%d sigma=%.6g ESS=%.4f (target %.4f) components=%d converged=%s",
         case["name"], done.iteration, done.n_samples, done.sigma, done.ess, done.ess_target,
         done.n_components, done.converged)
