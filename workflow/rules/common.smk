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


def _overrides():
    """The keys given on the command line with ``--config`` (they override the files)."""
    return getattr(getattr(workflow, "config_settings", None), "config", None) or {}


def _config_source(key):
    """Where a configuration key's value came from: ``--config`` or the config files."""
    return "--config" if str(key).split(".")[0] in _overrides() else _config_files()


from sintercal.config.check import config_errors  # noqa: E402

_problems = config_errors(config, workflow.source_path("../schemas/config.schema.yaml"))
if _problems:  # concise "key 'filter.n_sample': ..." lines before Snakemake's own validation
    import re as _re

    _keys = [m.group(1) for m in (_re.match(r"key '([^']+)'", p) for p in _problems) if m]
    _sources = sorted({_config_source(k) for k in _keys} or {_config_files()})
    raise WorkflowError(f"invalid workflow configuration in {' and '.join(_sources)}:\n  "
                        + "\n  ".join(_problems))
validate(config, "../schemas/config.schema.yaml", set_default=True)

from sintercal.config import load_case  # noqa: E402
from sintercal.errors import SintercalError  # noqa: E402
from sintercal.io.absorption import case_trace_spec, trace_key  # noqa: E402
from sintercal.io.batch import batch_slices, n_batches  # noqa: E402
from sintercal.io.seeds import case_seed  # noqa: E402
from sintercal.problem import settings_from_config  # noqa: E402
from sintercal.engine.warm import (GROUPS as KERNEL_GROUPS, engine_groups, group_laws,  # noqa: E402
                                   warm_groups)

CASE_DIR = Path(config["case_dir"])
_known = sorted(p.stem for p in CASE_DIR.glob("*.yaml"))
for _name in config["cases"]:
    if _name not in _known:
        raise WorkflowError(f"{_config_source('cases')}: key 'cases': unknown case {_name!r}; no file "
                            f"{CASE_DIR / f'{_name}.yaml'}; known cases: {', '.join(_known)}")


def _load(name):
    try:
        return load_case(CASE_DIR / f"{name}.yaml")
    except SintercalError as exc:  # names file and key
        raise WorkflowError(f"case {name!r} (listed under key 'cases' in {_config_source('cases')}): "
                            f"{exc}") from None


CASES = {name: _load(name) for name in config["cases"]}


def subset_name(cases):
    """Folder name of a case subset's summaries: the sorted case names joined by '+', or, past
    80 characters, the number of cases and a hash of the names."""
    import hashlib

    name = "+".join(sorted(cases))
    if len(name) <= 80:
        return name
    return f"{len(cases)}_cases_{hashlib.sha256(name.encode()).hexdigest()[:12]}"


# The summaries across cases (table5.csv, model_comparison.csv, summary.png) belong to the case
# list of the config files. A run that picks its cases on the command line (--config cases=[...])
# writes them under results/subsets/<name>/, so that it leaves the full run's summaries, and its
# "Nothing to be done", as they were.
SUBSET = "cases" in _overrides()
SUMMARY_DIR = f"results/subsets/{subset_name(CASES)}" if SUBSET else "results"
SUMMARY_LOGS = f"logs/subsets/{subset_name(CASES)}" if SUBSET else "logs"
MAX_ITERATIONS = config["iterations"]
# batch_size null (the local default): one job per case runs the whole filter in one process.
# An integer (cluster profiles): every iteration's samples are simulated in batch jobs of that
# size, chained per iteration through the `analyse` checkpoint until the run converges.
BATCH_SIZE = config["batch_size"]
SPLIT = BATCH_SIZE is not None


def _samples_per_iteration(name):
    """A case's samples per iteration: the workflow's filter block under the case's own; a bad
    case filter block stops the run here, naming the case file and key."""
    try:
        return settings_from_config(config["filter"], CASES[name]).n_samples
    except SintercalError as exc:
        raise WorkflowError(f"case {name!r}: {exc}") from None


N_SAMPLES = {name: _samples_per_iteration(name) for name in CASES}
# numba warm-up, one local job per kernel group (they compile disjoint kernels, in parallel). Its
# params are the group's laws, never the cases, so it reruns only when its marker is missing or
# the engine's laws change. (Not ancient(): Snakemake 9 then leaves the jobs after a rerun
# warm-up unexamined, even those with missing outputs.)
WARM_GROUPS = warm_groups(list(CASES.values()))
OPTICS_WARM = [f"results/.numba/{g}.txt" for g in WARM_GROUPS if g == "optics"]


def engine_warm(wildcards):
    """The warm-up markers of the kernel groups this case's engine runs (only these: a case of
    another law added to the run adds no input to this case's jobs)."""
    return [f"results/.numba/{g}.txt" for g in engine_groups(CASES[wildcards.case])]


def _trace_of(case):
    """(material, key, spec): the trace a case's DEM table comes from (shared by equal specs)."""
    material = case.material["name"]
    spec = case_trace_spec(case, config["raytrace"], config["seed"])
    return material, trace_key(spec), spec


TRACES = {}  # (material, key) -> spec: one absorption job each
TRACE_DIR = {}  # case -> results/materials/<material>/<key>
for _name, _case in CASES.items():
    _material, _key, _spec = _trace_of(_case)
    TRACES[(_material, _key)] = _spec
    TRACE_DIR[_name] = f"results/materials/{_material}/{_key}"


wildcard_constraints:
    case="|".join(CASES),
    iteration=r"\d{3}",
    batch=r"\d{3}",
    material=r"[a-z0-9_]+",
    trace=r"[0-9a-f]{12}",
    kernels="|".join(KERNEL_GROUPS),


def case_file(wildcards):
    return str(CASE_DIR / f"{wildcards.case}.yaml")


def trace_files(wildcards):
    """The shared trace and fit of a case's material and trace settings."""
    d = TRACE_DIR[wildcards.case]
    return {"raytrace": f"{d}/raytrace.h5", "raytrace_csv": f"{d}/raytrace.csv",
            "absorption": f"{d}/absorption_fit.h5", "absorption_csv": f"{d}/absorption_fit.csv"}


def absorption_table(wildcards):
    return trace_files(wildcards)["absorption"]


def trace_params(wildcards):
    try:
        return TRACES[(wildcards.material, wildcards.trace)]
    except KeyError:
        raise WorkflowError(f"no case of this run traces material {wildcards.material!r} with key "
                            f"{wildcards.trace!r}; known: "
                            f"{', '.join(f'{m}/{k}' for m, k in TRACES)}") from None


def case_material(wildcards):
    """The material file of a case (its values are part of the case's physics)."""
    return os.path.relpath(CASES[wildcards.case].material["source_file"])


def case_data(wildcards):
    """The measured series of a case, relative to the working directory (inputs, so that editing
    the data reruns the calibration; relative, so that a moved project is still complete)."""
    case = CASES[wildcards.case]
    experiments = [*case.experiments, *[e for e in [case.holdout_experiment] if e]]
    files = [os.path.relpath(f) for e in experiments for f in e.data_files.values()]
    return sorted(files + [os.path.relpath(f) for f in case.source_files[1:]])  # + extended cases


from snakemake.rules import Rule as _Rule  # noqa: E402

#: whether this Snakemake takes a priority function (a job's priority from its wildcards)
PRIORITY_FUNCTIONS = hasattr(_Rule, "expand_priority")


def _expected_wall_times():
    """The shipped cases' calibrate wall times [s] (workflow/expected_wall_times.tsv), by case."""
    rows = Path(workflow.source_path("../expected_wall_times.tsv")).read_text().splitlines()
    pairs = (line.split("\t") for line in rows if line and not line.startswith("#"))
    return {case: float(s) for case, s in list(pairs)[1:]}


EXPECTED_WALL_S = _expected_wall_times()


def calibrate_priority(wildcards):
    """Longest case first: its calibrate job's last recorded wall time [s] (the rule's
    `benchmark:` file); without a readable record, the shipped expectation
    (workflow/expected_wall_times.tsv), else 0. Two long cases started last would leave one core
    idle."""
    record = Path(f"benchmarks/out/workflow/calibrate/{wildcards.case}.tsv")
    try:
        return float(record.read_text().splitlines()[-1].split("\t")[0])
    except (OSError, IndexError, ValueError):
        return EXPECTED_WALL_S.get(wildcards.case, 0.0)


def root_seed(wildcards):
    return case_seed(config["seed"], wildcards.case)


def step_file(case, iteration, name):
    return f"results/{case}/steps/{int(iteration):03d}/{name}"


def case_batches(case):
    """The batch labels of one iteration of a case (split runs only)."""
    return [f"{b:03d}" for b in range(n_batches(N_SAMPLES[case], BATCH_SIZE))] if SPLIT else []


def batch_rows(wildcards):
    rows = batch_slices(N_SAMPLES[wildcards.case], BATCH_SIZE)[int(wildcards.batch)]
    return [rows.start, rows.stop]


def analysed_before(wildcards):
    """The analysed iterations 0 .. i-1 that iteration i's proposal and analysis pool."""
    return [step_file(wildcards.case, j, "analysed.h5") for j in range(int(wildcards.iteration))]


def iteration_batches(wildcards):
    return [step_file(wildcards.case, wildcards.iteration, f"batch_{b}.h5") for b in case_batches(wildcards.case)]


def analysed_chain(wildcards):
    """Every analysed iteration of a split run, walking the checkpoint until the run ends
    (converged, or MAX_ITERATIONS): the data-dependent length of the DAG."""
    from sintercal.pipeline import is_final

    likelihood = CASES[wildcards.case].likelihood
    files = []
    for i in range(MAX_ITERATIONS):
        path = checkpoints.analyse.get(case=wildcards.case, iteration=f"{i:03d}").output[0]
        files.append(path)
        if is_final(path, likelihood, MAX_ITERATIONS):
            break
    return files


CASE_TABLES = ("calibration.h5", "iterations.csv", "posterior_summary.csv", "predictive.csv",
               "samples.csv", "rmse.csv", "correlation.csv", "evidence.csv", "energy.csv",
               "posterior.nc")
CASE_PLOTS = ("predictive", "corner", "iterations", "absorption")
#: named outputs of the job that writes a case's tables (its figures: rule plot_case)
CASE_OUTPUTS = {"h5": "calibration.h5", "iterations": "iterations.csv",
                "posterior": "posterior_summary.csv", "predictive": "predictive.csv",
                "samples": "samples.csv", "rmse": "rmse.csv", "correlation": "correlation.csv",
                "evidence": "evidence.csv", "energy": "energy.csv", "netcdf": "posterior.nc"}
#: outputs of rule plot_case, by figure name
PLOT_OUTPUTS = {name: report(f"results/{{case}}/plots/{name}.png", caption=f"../report/{name}.rst",
                             category="Cases", subcategory="{case}",
                             labels={"case": "{case}", "figure": name})
                for name in CASE_PLOTS}


#: per-case tables shown in the report (output key -> caption file under workflow/report/)
REPORT_TABLES = {"posterior": "posterior_summary", "rmse": "rmse", "evidence": "evidence"}


def case_output_files():
    files = {k: f"results/{{case}}/{v}" for k, v in CASE_OUTPUTS.items()}
    for key, caption in REPORT_TABLES.items():
        files[key] = report(files[key], caption=f"../report/{caption}.rst", category="Cases",
                            subcategory="{case}", labels={"case": "{case}", "table": caption})
    return files


def case_outputs(case):
    out = [f"results/{case}/{name}" for name in CASE_TABLES]
    if config["plots"]:
        out += [f"results/{case}/plots/{name}.png" for name in CASE_PLOTS]
    return out


HOLDOUT_CASES = [name for name, case in CASES.items() if case.holdout_experiment]


def holdout_outputs(case):
    out = [f"results/{case}/holdout.csv"]
    if config["plots"]:
        out.append(f"results/{case}/plots/holdout.png")
    return out


PREDICT_CASES = [name for name, case in CASES.items() if case.predict]


def prediction_outputs(case):
    out = [f"results/{case}/predictions.csv"]
    if config["plots"]:
        out.append(f"results/{case}/plots/predictions.png")
    return out


def final_outputs():
    out = [o for case in CASES for o in case_outputs(case)] + [f"{SUMMARY_DIR}/table5.csv",
                                                              f"{SUMMARY_DIR}/parameters_vs_energy.csv"]
    out += [o for case in HOLDOUT_CASES for o in holdout_outputs(case)]
    out += [o for case in PREDICT_CASES for o in prediction_outputs(case)]
    out.append(f"{SUMMARY_DIR}/model_comparison.csv")
    if config["plots"]:
        out += [f"{SUMMARY_DIR}/summary.png", f"{SUMMARY_DIR}/parameters_vs_energy.png"]
    return out
