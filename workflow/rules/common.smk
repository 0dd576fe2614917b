# Shared set-up: config validation, case loading, paths and input functions (no rules but warm-up).
import os

# Single-threaded BLAS/OpenMP for every job (inherited by script subprocesses and cluster jobs,
# which re-parse this file). numba's threads follow each rule's `threads:`.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS"):
    os.environ[_var] = "1"

from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version, validate

min_version("9.0")


def _config_files():
    files = [str(f) for f in getattr(workflow, "configfiles", [])] or ["config/config.yaml"]
    return " + ".join(files)


from sintercal.io.configcheck import config_errors  # noqa: E402

_problems = config_errors(config, workflow.source_path("../schemas/config.schema.yaml"))
if _problems:  # concise "key 'filter.n_sample': ..." lines before Snakemake's own validation
    raise WorkflowError(f"invalid workflow configuration in {_config_files()}:\n  "
                        + "\n  ".join(_problems))
validate(config, "../schemas/config.schema.yaml", set_default=True)

from sintercal.config import load_case  # noqa: E402
from sintercal.errors import SintercalError  # noqa: E402
from sintercal.io.batch import batch_slices, n_batches  # noqa: E402
from sintercal.io.seeds import case_seed  # noqa: E402

CASE_DIR = Path(config["case_dir"])
_known = sorted(p.stem for p in CASE_DIR.glob("*.yaml"))
for _name in config["cases"]:
    if _name not in _known:
        raise WorkflowError(f"{_config_files()}: key 'cases': unknown case {_name!r}; no file "
                            f"{CASE_DIR / f'{_name}.yaml'}; known cases: {', '.join(_known)}")


def _load(name):
    try:
        return load_case(CASE_DIR / f"{name}.yaml")
    except SintercalError as exc:  # names file and key
        raise WorkflowError(f"case {name!r} (listed under key 'cases' in {_config_files()}): "
                            f"{exc}") from None


CASES = {name: _load(name) for name in config["cases"]}
N_SAMPLES = config["filter"]["n_samples"]
BATCH_SIZE = config["batch_size"]
N_ITERATIONS = config["iterations"]
ITERATIONS = [f"{i:03d}" for i in range(N_ITERATIONS)]
BATCHES = [f"{b:03d}" for b in range(n_batches(N_SAMPLES, BATCH_SIZE))]
LAST = ITERATIONS[-1]
NUMBA_WARM = "results/.numba_warm.txt"


wildcard_constraints:
    case="|".join(CASES),
    iteration=r"\d{3}",
    batch=r"\d{3}",


def case_file(wildcards):
    return str(CASE_DIR / f"{wildcards.case}.yaml")


def case_data(wildcards):
    """The measured series of a case (inputs, so that editing the data reruns the calibration)."""
    case = CASES[wildcards.case]
    return sorted(e[obs] for e in case["experiments"] for obs in e["data"])


def root_seed(wildcards):
    return case_seed(config["seed"], wildcards.case)


def iteration_file(case, iteration, name):
    return f"results/{case}/iterations/{int(iteration):03d}/{name}"


def batch_rows(wildcards):
    rows = batch_slices(N_SAMPLES, BATCH_SIZE)[int(wildcards.batch)]
    return [rows.start, rows.stop]


def previous_analysed(wildcards):
    """propose of iteration i reads the analysed iteration i-1."""
    return iteration_file(wildcards.case, int(wildcards.iteration) - 1, "analysed.h5")


def history(wildcards):
    """filter of iteration i pools the analysed iterations 0 .. i-1."""
    return [iteration_file(wildcards.case, j, "analysed.h5") for j in range(int(wildcards.iteration))]


def propose_history(wildcards):
    """propose of iteration i needs the iterations pooled by i-1's filter: 0 .. i-2."""
    return [iteration_file(wildcards.case, j, "analysed.h5") for j in range(int(wildcards.iteration) - 1)]


def case_outputs(case):
    out = [f"results/{case}/{name}" for name in ("calibration.h5", "iterations.csv",
                                                 "posterior_summary.csv", "predictive.csv",
                                                 "samples.csv", "rmse.csv", "correlation.csv")]
    if config["plots"]:
        out += [f"results/{case}/plots/{name}.png" for name in ("predictive", "corner",
                                                                "iterations", "absorption")]
    return out


def final_outputs():
    out = [o for case in CASES for o in case_outputs(case)] + ["results/table5.csv"]
    if config["plots"]:
        out.append("results/summary.png")
    return out
