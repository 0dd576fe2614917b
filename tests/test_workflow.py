"""The Snakemake workflow: lint, dry runs, bad input at parse time, one tiny real run and a rerun.

The real runs (config/test.yaml: 2 cases, at most 8 iterations of 8 samples) happen in temporary
copies of the repository so that results/ of the checkout are untouched.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
COPY = ("Snakefile", "workflow", "config", "data", "profiles")
SNAKEMAKE = [sys.executable, "-m", "snakemake"]


def _env():
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    return env


def snakemake(*args, cwd=REPO, timeout=600, env=None):
    return subprocess.run(SNAKEMAKE + list(args), cwd=cwd, capture_output=True, text=True,
                          env=dict(_env(), **(env or {})), timeout=timeout)


def copy_repo(dst: Path) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for name in COPY:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dst / name)
    return dst


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One finished run of ``config/test.yaml`` in a copy of the project, and what it printed;
    the tests that start from a finished run work on copies of it (a copied project is complete:
    ``test_tiny_real_run_rerun_and_moved_project``)."""
    root = copy_repo(tmp_path_factory.mktemp("tiny") / "project")
    res = snakemake(*TINY, "--cores", "2", cwd=root)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    return root, res.stdout + res.stderr


def finished_copy(tiny_run, dst: Path) -> tuple[Path, str]:
    """A copy of :func:`tiny_run`'s project at ``dst`` (file times kept) and the run's output."""
    root, out = tiny_run
    shutil.copytree(root, dst, symlinks=True)
    return dst, out


# ---------------------------------------------------------------- library glue (fast)

def test_a_job_pins_numba_to_its_threads_and_a_figure_job_never_imports_it():
    """start_job limits numba to the job's threads whether numba is imported after it (its pool,
    through NUMBA_NUM_THREADS) or before (set_num_threads); a figure job's imports leave numba out
    (its import is a third of a second of every such job)."""
    code = ("import sys\n{before}from sintercal.pipeline import start_job\nstart_job(None, {threads})\n"
            "{imports}print('numba' in sys.modules)\n"
            "import numba\nprint(numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS)\n")
    env = {k: v for k, v in _env().items() if k != "NUMBA_NUM_THREADS"}
    pool = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    figures = "import sintercal.report.figures, sintercal.io.tables\n"
    for before, threads, imports in (("", 1, figures), ("", 64, ""), ("import numba\n", 1, "")):
        res = subprocess.run([sys.executable, "-c", code.format(before=before, threads=threads,
                                                                imports=imports)],
                             capture_output=True, text=True, env=env)
        assert res.returncode == 0, res.stderr
        imported, counts = res.stdout.split("\n")[:2]
        assert imported == str(bool(before))
        active, size = map(int, counts.split())
        assert active == min(threads, pool), (before, threads, res.stdout)
        assert size == (pool if before else min(threads, pool))


def test_job_seeds_are_deterministic_and_distinct():
    from sintercal.io.seeds import case_seed, job_seed

    assert job_seed(0, "ps_e19", "dem", 1, 2) == job_seed(0, "ps_e19", "dem", 1, 2)
    seeds = {job_seed(0, c, "dem", i, b) for c in ("pa12_e192", "ps_e19") for i in range(3)
             for b in range(3)}
    assert len(seeds) == 18
    assert case_seed(0, "ps_e19") != case_seed(1, "ps_e19")
    with pytest.raises(ValueError, match="stream"):
        job_seed(0, "ps_e19", "nope")


def test_batch_slices_tile_the_samples():
    from sintercal.io.batch import batch_slices

    rows = batch_slices(10, 4)
    assert [(s.start, s.stop) for s in rows] == [(0, 4), (4, 8), (8, 10)]
    assert len(batch_slices(80, 80)) == 1


def test_csv_writes_12_significant_digits(tmp_path):
    from sintercal.io.tables import read_csv, write_csv

    # CSV files are for reading (HDF5 holds full float64): 12 digits, half a unit of the 12th at most
    x = np.random.default_rng(0).normal(size=50) * 10.0 ** np.arange(-25, 25)
    write_csv(pd.DataFrame({"value_s": x}), tmp_path / "t.csv")
    back = read_csv(tmp_path / "t.csv")["value_s"].to_numpy()
    assert np.all(np.abs(back - x) <= 5e-12 * np.abs(x))
    assert not np.array_equal(back, x)
    assert (tmp_path / "t.csv").read_text().splitlines()[0] == "value_s"  # no index column


def test_config_errors_name_the_key():
    from sintercal.config.check import config_errors

    schema = REPO / "workflow/schemas/config.schema.yaml"
    assert config_errors({"cases": ["ps_e19"]}, schema) == []
    msg = config_errors({"filter": {"n_sample": 3}}, schema)
    assert len(msg) == 1 and "filter.n_sample" in msg[0]


# ---------------------------------------------------------------- parse time

def test_lint():
    """Snakemake's linter finds nothing but the missing per-rule conda environment: the software
    stack is the pip-installed package (README), which no untested environment file duplicates."""
    res = snakemake("--lint")
    out = res.stdout + res.stderr
    findings = re.findall(r"^\s+\* (.+?):$", out, re.M)
    assert findings, out  # the linter ran and reported per rule
    assert set(findings) == {"Specify a conda environment or container for each rule."}, out


def _job_counts(out):
    return dict(re.findall(r"^(\w+)\s+(\d+)$", out[out.index("Job stats"):], re.M))


def test_dry_run_default_config():
    res = snakemake("-n", "--forceall")  # the whole DAG, whatever results/ already holds
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    # one job per case runs its whole filter and one draws its figures; two materials (PA12,
    # PS) -> two absorption jobs; three kernel groups to warm; Table 5, its figures and the model
    # comparison across the cases
    assert _job_counts(out) == {"warm_numba": "3", "absorption": "2", "calibrate": "6",
                                "plot_case": "6", "summarize": "1", "plot_summary": "1",
                                "model_comparison": "1", "all": "1", "total": "21"}, out


def test_dry_run_split_iterations_become_batch_jobs():
    """batch_size (cluster profiles): the first iteration's propose, dem_batch and analyse jobs
    are known before it runs; the analyse checkpoint decides what follows."""
    res = snakemake("-n", "--forceall", "--config", "batch_size=20")
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    counts = _job_counts(out)
    assert counts["propose"] == "6" and counts["dem_batch"] == str(6 * 4), out
    assert counts["analyse"] == "6" and "calibrate" not in counts, out


def test_calibration_priority_survives_an_unreadable_record(tmp_path):
    """calibrate jobs take their last recorded wall time as priority (longest first, so that two
    long cases do not start last); a record that cannot be read counts as none."""
    root = copy_repo(tmp_path / "project")
    records = root / "benchmarks/out/workflow/calibrate"
    records.mkdir(parents=True)
    (records / "ps_e27.tsv").write_text("s\th:m:s\n28.5\t0:00:28\n")
    (records / "ps_e19.tsv").write_text("not a benchmark record")
    res = snakemake("-n", "--forceall", "--cores", "2", cwd=root)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]


def test_a_first_run_starts_the_longest_cases_first():
    """Without records of its own, a run orders its calibrations by the shipped expectation
    (workflow/expected_wall_times.tsv, the first column of a benchmark record): every case of the
    default config has one, and its two long cases lead."""
    import yaml

    lines = (REPO / "workflow/expected_wall_times.tsv").read_text().splitlines()
    rows = [line.split("\t") for line in lines if line and not line.startswith("#")]
    assert rows[0] == ["case", "s"]
    expected = {case: float(s) for case, s in rows[1:]}
    default = yaml.safe_load((REPO / "config/config.yaml").read_text())["cases"]
    assert set(default) <= set(expected)
    assert sorted(default, key=expected.get)[-2:] == ["pa12_e192", "ps_e27"]
    assert all(s > 0 for s in expected.values())


def test_cases_of_one_material_share_one_trace():
    res = snakemake("-n", "--forceall", "--config", "cases=[ps_e19,ps_e21]")
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    traces = set(re.findall(r"results/materials/(ps/[0-9a-f]{12})/raytrace\.h5", out))
    assert len(traces) == 1, out
    # other trace settings: another trace (another key), not the shared one
    res2 = snakemake("-n", "--forceall", "--configfile", "config/test.yaml", "--config",
                     "cases=[ps_e19]")  # test.yaml: 1000 rays, no convergence check
    out2 = res2.stdout + res2.stderr
    assert res2.returncode == 0, out2
    other = set(re.findall(r"results/materials/(ps/[0-9a-f]{12})/raytrace\.h5", out2))
    assert len(other) == 1 and other != traces, out2


def test_schema_has_description_and_default_everywhere():
    import yaml

    schema = yaml.safe_load((REPO / "workflow/schemas/config.schema.yaml").read_text())
    assert schema["$schema"].endswith("2020-12/schema")

    def walk(node, path):
        assert node.get("additionalProperties") is False, path
        for key, sub in node["properties"].items():
            assert "description" in sub and "default" in sub, f"{path}.{key}"
            if sub.get("type") == "object":
                walk(sub, f"{path}.{key}")

    walk(schema, "config")
    readme = (REPO / "config/README.md").read_text()
    for key in schema["properties"]:
        assert f"`{key}" in readme, f"config/README.md does not document {key}"


@pytest.mark.parametrize("override, expect", [
    ("seed=-1", ["invalid workflow configuration in --config", "key 'seed'"]),
    ("cases=[ps_e91]", ["--config: key 'cases'", "ps_e91"]),
    # snakemake reads True and False as booleans, any other spelling as text: say how to write it
    ("plots=false", ["invalid workflow configuration in --config", "key 'plots'",
                     "(on the command line write False)"]),
])
def test_bad_command_line_config_is_blamed_on_the_command_line(override, expect):
    """A value given with --config is reported as coming from --config, not from the files."""
    res = snakemake("-n", "--config", override)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    for piece in expect:
        assert piece in out, out
    blamed = [line for line in out.splitlines() if "invalid workflow configuration" in line or "key 'cases'" in line]
    assert blamed and not any("config/config.yaml" in line for line in blamed), out


@pytest.mark.parametrize("edit, expect", [
    (("iterations: 50", "itrations: 50"), ["config/config.yaml", "key 'itrations'"]),
    (("  n_samples: 80", "  n_sample: 80"), ["config/config.yaml", "key 'filter.n_sample'"]),
    (("cases: [pa12_e192, ps_e19,", "cases: [pa12_e192, ps_e91,"),
     ["config/config.yaml", "key 'cases'", "ps_e91"]),
])
def test_bad_config_fails_dry_run_naming_file_and_key(tmp_path, edit, expect):
    root = copy_repo(tmp_path)
    cfg = root / "config/config.yaml"
    text = cfg.read_text()
    assert edit[0] in text
    cfg.write_text(text.replace(edit[0], edit[1]))
    res = snakemake("-n", cwd=root)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    for piece in expect:
        assert piece in out, out


def test_typo_in_case_file_fails_dry_run_naming_file_and_key(tmp_path):
    root = copy_repo(tmp_path)
    case = root / "config/cases/ps_e19.yaml"
    case.write_text(case.read_text().replace("end_time_s:", "end_tme_s:"))
    res = snakemake("-n", cwd=root)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert "ps_e19.yaml" in out and "end_tme_s" in out, out


# ---------------------------------------------------------------- real runs

CASE_FILES = ("calibration.h5", "iterations.csv", "posterior_summary.csv", "predictive.csv",
              "samples.csv", "rmse.csv", "correlation.csv", "evidence.csv", "energy.csv",
              "posterior.nc", "plots/predictive.png", "plots/corner.png", "plots/iterations.png",
              "plots/absorption.png")
TINY = ("--configfile", "config/test.yaml")


@pytest.mark.slow
def test_auto_on_posterior_draws_agrees_with_the_finer_dynamic_model(tiny_run, tmp_path):
    """benchmarks/cap_release.py on the tiny run's posteriors: every draw runs, and ``auto`` stays
    within the 2e-3 in a/R of the dynamic model at a quarter of the step that the engine's own
    fidelity tests allow, at the measured neck times."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_cap_release", REPO / "benchmarks/cap_release.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    root, _ = tiny_run
    table = bench.main(["--results", str(root / "results"), "--draws", "6", "--out", str(tmp_path),
                        "pa12_e192", "ps_e19"])
    assert (tmp_path / "cap_release.csv").is_file()
    assert list(table["case"]) == ["pa12_e192", "ps_e19"] == list(table["experiment"])
    assert (table[["n_quasistatic", "n_hybrid", "n_dynamic"]].sum(axis=1) == 6).all()
    assert (table["n_qs_cap_rising"] <= table["n_qs_rows_at_cap"]).all()
    assert (table["max_dneck_at_data"] <= 2e-3).all(), table
    assert (table["max_dneck_at_data"] <= table["max_dneck_all_rows"]).all()


@pytest.mark.slow
def test_tiny_real_run_rerun_and_moved_project(tiny_run, tmp_path):
    import h5py
    import yaml

    from sintercal.calibration.store import checksum

    root, _ = finished_copy(tiny_run, tmp_path / "project")
    test_cfg = yaml.safe_load((root / "config/test.yaml").read_text())
    n, max_iterations = test_cfg["filter"]["n_samples"], test_cfg["iterations"]
    for case in test_cfg["cases"]:
        d = root / "results" / case
        for name in CASE_FILES:
            assert (d / name).is_file(), f"missing {d / name}"
        it = pd.read_csv(d / "iterations.csv")
        for col in ("iteration", "n_samples", "beta", "ess_per_iteration_n", "ess_target", "ess_pooled",
                    "log_evidence", "log_evidence_se", "n_components", "converged"):
            assert col in it.columns
        assert it["iteration"].tolist() == list(range(len(it))) and len(it) <= max_iterations
        assert (it["n_samples"] == n).all()
        beta = it["beta"].to_numpy()
        assert np.all(np.diff(beta) >= 0) and 0 < beta[0] and beta[-1] <= 1
        ess, target = it["ess_per_iteration_n"].to_numpy(), it["ess_target"].to_numpy()
        rose = (beta < 1) & (np.diff(beta, prepend=0.0) > 0)  # a tempering step: ESS on target
        stayed = (beta < 1) & ~rose  # beta could not rise: the ESS is short of its target
        assert np.all(np.abs(ess[rose] - target[rose]) <= 1e-6)
        assert np.all(ess[stayed] <= target[stayed] + 1e-9)
        # the run is done (converged) or used all its iterations, and says which
        assert it["converged"].iloc[-1] or len(it) == max_iterations
        pred = pd.read_csv(d / "predictive.csv")
        for col in ("dataset", "observable", "time_s", "experiment", "best", "q05", "q50", "q95",
                    "unit"):
            assert col in pred.columns
        assert set(pred["observable"]) == {"neck_ratio", "temperature"}
        assert set(pred["unit"]) == {"-", "degC"}
        # every row names the best sample's sintering stage; the paper law's laser pairs sinter
        # visco-elastically (docs/model.md)
        from sintercal.engine.layout import REGIME_NAMES
        assert set(pred["regime"]) <= set(REGIME_NAMES.values())
        assert "visco-elastic" in set(pred["regime"])
        temps = pred[pred["observable"] == "temperature"]  # degC like the data files
        assert 20 < temps["experiment"].min() < 300
        assert np.all(pred["q05"] <= pred["q50"] + 1e-12) and np.all(pred["q50"] <= pred["q95"] + 1e-12)
        # the band of a new measurement: on the measured rows only, and it contains the parameters'
        on_data = pred["grid"] == "data"
        assert pred.loc[on_data, "q05_measured"].notna().all() and pred.loc[~on_data, "q05_measured"].isna().all()
        assert np.all(pred.loc[on_data, "q05_measured"] < pred.loc[on_data, "q95_measured"])
        rmse = pd.read_csv(d / "rmse.csv")
        assert np.all(rmse["inside_90_measured"] >= rmse["inside_90"])
        post = pd.read_csv(d / "posterior_summary.csv")
        assert len(post) == len(yaml.safe_load((root / f"config/cases/{case}.yaml").read_text())
                                ["parameters"])
        assert (post["at_posterior"] == (beta[-1] == 1.0)).all()
        assert (post["converged"] == it["converged"].iloc[-1]).all()
        ev = pd.read_csv(d / "evidence.csv")
        assert list(ev.columns[:4]) == ["case", "log_evidence", "mc_error", "n_simulations"]
        assert ev["n_simulations"].iloc[0] == n * len(it)
        assert ev["log_evidence"].iloc[0] == it["log_evidence"].iloc[-1]
        # one naming convention: a series is named by what it observes, its unit is a column
        assert set(pred["series"].str.split(".").str[1]) == {"neck_ratio", "temperature"}
        assert set(rmse["series"]) == set(pred["series"])
        with h5py.File(d / "calibration.h5", "r") as f:
            assert f.attrs["unit_system"] == "SI" and f.attrs["likelihood"] == "bayesian"
            assert {"raytrace", "absorption_fit", "experiment", "iterations", "posterior",
                    "evidence"} <= set(f)
            assert len(f["iterations"]) == len(it)
            assert set(f["experiment"]) == set(pred["series"])
            assert set(f["iterations/000/simulations"]) == set(pred["series"])
            # the temperature renamed from its likelihood name: the store's checksum, named so
            for k, g in f["iterations"].items():
                assert "checksum" not in g.attrs
                with h5py.File(next((d / "store").glob(f"*/iteration_{k}.h5")), "r") as src:
                    assert g.attrs["store_checksum"] == checksum(src[f"iterations/{k}"]) == \
                        src[f"iterations/{k}"].attrs["checksum"]
            temperature = next(s for s in f["experiment"] if s.endswith(".temperature"))
            assert f[f"experiment/{temperature}/values"].attrs["units"] == "K"
            assert f[f"experiment/{temperature}/times_s"].attrs["units"] == "s"
            pg = f["posterior"]
            assert pg["samples"].shape[1] == len(post) and list(pg["samples"].attrs["names"]) == list(post["parameter"])
            assert len(pg["samples"].attrs["units"]) == len(post) and "-" not in list(pg.attrs["units"])
            assert pg["weights"].attrs["units"] == "1"
            np.testing.assert_array_equal(pg.attrs["at_bound"], post["at_bound"].to_numpy(bool))

            def one_units_name(name, obj):  # our float datasets: "units", never "unit" or JSON text
                if isinstance(obj, h5py.Dataset) and not name.startswith(("raytrace", "absorption_fit")):
                    assert "unit" not in obj.attrs, name
                    units = obj.attrs.get("units")
                    assert units is not None or obj.dtype.kind != "f", name
                    assert not (isinstance(units, str) and units.startswith("[")), name
            f.visititems(one_units_name)
        # posterior.nc in ArviZ's groups: az.loo and az.summary run on the file
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import arviz as az
            idata = az.from_netcdf(d / "posterior.nc")
            loo = az.loo(idata)
        assert loo["n_data_points"] == (pred["grid"] == "data").sum() and np.isfinite(loo["elpd_loo"])
        summary = list(az.summary(idata, kind="stats").index)
        # the parameters, then each series' noise sigma (these cases give every series its own)
        assert summary == list(post["parameter"]) + [f"sigma_{s}" for s in sorted(set(pred["series"]), key=list(pred["series"]).index)]
        assert idata.posterior[f"sigma_{case}.neck_ratio"].attrs["units"] == "1"
        np.testing.assert_allclose(idata.log_likelihood["measurements"].sum("observation"),
                                   idata.sample_stats["log_likelihood"], rtol=1e-10)
    t5 = pd.read_csv(root / "results/table5.csv")
    assert list(t5.columns[:11]) == ["case", "material", "energy_uJ", "parameter", "unit", "mean",
                                     "std", "q05", "q50", "q95", "best"]
    assert {"at_bound", "at_posterior", "mean_se", "q05_se", "q95_se"} <= set(t5.columns)
    assert set(t5["case"]) == set(test_cfg["cases"])
    # the energy factor of every laser case, one row per experiment: above 1, the lumped balance
    # needs more energy than was irradiated (docs/model.md)
    absorbed = t5[t5["parameter"] == "absorbed_over_irradiated"].set_index("case")
    assert set(absorbed.index) == set(test_cfg["cases"]) and (absorbed["unit"] == "-").all()
    assert (absorbed["q05"] <= absorbed["q50"]).all() and (absorbed["q50"] <= absorbed["q95"]).all()
    assert absorbed.loc["pa12_e192", "energy_uJ"] == pytest.approx(192.0)
    assert absorbed.loc["pa12_e192", "q50"] > 1.0
    assert (root / "results/summary.png").is_file()
    assert "flags" in t5.columns
    # the posterior-predictive checks of every series, and each series' learned sigma
    for case in test_cfg["cases"]:
        rmse = pd.read_csv(root / "results" / case / "rmse.csv")
        for col in ("lag1_innovation", "lag1_limit", "runs_z", "sigma_q50", "sigma_prior_scale", "flags"):
            assert col in rmse.columns, col
        assert (rmse["sigma_q05"] <= rmse["sigma_q50"]).all() and (rmse["sigma_q50"] <= rmse["sigma_q95"]).all()
    # a calibrated parameter set runs again from the case's own tables: the best sample's curve is
    # predictive.csv's 'best', and posterior.nc's draws run as a batch with their values beside them
    from sintercal.cli import main as cli

    d = root / "results" / "ps_e19"
    out = tmp_path / "best.csv"
    case_file = str(root / "config/cases/ps_e19.yaml")
    pred = pd.read_csv(d / "predictive.csv")
    model = pred[(pred["grid"] == "model") & (pred["observable"] == "neck_ratio")]
    # full precision from calibration.h5; the CSV's 12 significant digits move the curve by ~1e-8
    table = next((root / "results" / "materials" / "ps").glob("*/absorption_fit.h5"))  # this run's rays
    for source, tol in (("calibration.h5", 1e-9), ("posterior_summary.csv", 1e-6)):
        assert cli(["simulate", case_file, "--from", str(d / source), "--stat", "best",
                    "--absorption", str(table), "--out", str(out)]) == 0
        run = pd.read_csv(out)
        best = np.interp(model["time_s"], run["time_s"], run["neck_ratio"])
        assert np.max(np.abs(best - model["best"].to_numpy())) < tol, source
    # from a calibration.h5 the table is the one stored in it, the run's own, without --absorption
    assert cli(["simulate", case_file, "--from", str(d / "calibration.h5"), "--stat", "best",
                "--out", str(out)]) == 0
    run = pd.read_csv(out)
    best = np.interp(model["time_s"], run["time_s"], run["neck_ratio"])
    assert np.max(np.abs(best - model["best"].to_numpy())) < 1e-9
    used = pd.read_csv(tmp_path / "best.parameters.csv")
    post = pd.read_csv(d / "posterior_summary.csv")
    assert len(used) == 1 and used.shape[1] == 1 + len(post)
    draws = tmp_path / "draws.csv"
    assert cli(["simulate", case_file, "--from", str(d / "posterior.nc"), "--draws", "3",
                "--out", str(draws)]) == 0
    assert sorted(pd.read_csv(draws)["sample"].unique()) == [0, 1, 2]
    assert len(pd.read_csv(tmp_path / "draws.parameters.csv")) == 3

    # every command of the README's simulate blocks runs as written on this run's results
    import re

    readme = (REPO / "README.md").read_text()
    commands = [line for block in re.findall(r"```bash\n(.*?)```", readme, re.S)
                for line in block.splitlines() if line.startswith(("sintercal simulate", "printf"))]
    assert len(commands) >= 5, commands
    for command in commands:
        done = subprocess.run(command, shell=True, cwd=root, capture_output=True, text=True, env=_env(),
                              timeout=600)
        assert done.returncode == 0, (command, done.stderr[-2000:])
    assert len(pd.read_csv(root / "draws.parameters.csv")) == 50

    again = snakemake(*TINY, "--cores", "2", cwd=root)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "Nothing to be done" in again.stdout + again.stderr
    rep = snakemake(*TINY, "--report", "report.html", cwd=root)
    assert rep.returncode == 0, rep.stdout[-3000:] + rep.stderr[-3000:]
    html = (root / "report.html").read_text()
    for name in ("summary.png", "table5.csv", "predictive.png", "corner.png", "iterations.png",
                 "tempering exponent beta"):  # the figures and a caption
        assert name in html, name
    assert html.count("image/png") >= 1 + 4 * len(test_cfg["cases"])  # embedded, self-contained
    moved = tmp_path / "moved"
    shutil.move(root, moved)  # a finished project moved elsewhere is still complete
    dry = snakemake(*TINY, "-n", cwd=moved)
    assert dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr, dry.stdout[-3000:]


def test_holdout_case_predicts_its_left_out_energy_and_lands_in_the_comparison(tmp_path):
    """A leave-one-out case (``extends`` + ``holdout``) calibrates on four PS energies, predicts the
    fifth in holdout.csv, and model_comparison.csv pools that prediction under the base case."""
    from sintercal.config import load_case

    root = copy_repo(tmp_path / "project")
    overlay = root / "config/holdout_test.yaml"
    overlay.write_text("cases: [ps_joint_kinetic, ps_joint_kinetic_without_e23]\niterations: 2\n"
                       "filter: {n_samples: 8, posterior_ess: 8}\nplots: false\n")
    res = snakemake("--configfile", "config/test.yaml", str(overlay), "--cores", "2", cwd=root)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    held = pd.read_csv(root / "results/ps_joint_kinetic_without_e23/holdout.csv")
    assert list(held.columns[:2]) == ["dataset", "energy_uJ"]
    assert {"time_s", "experiment", "q05", "q50", "q95", "regime"} <= set(held.columns)
    assert set(held["dataset"]) == {"ps_e23"} and np.allclose(held["energy_uJ"], 23.0, rtol=1e-12)
    neck = held[(held["observable"] == "neck_ratio") & (held["grid"] == "data")]
    case = load_case(root / "config/cases/ps_joint_kinetic.yaml")
    times, values = case.experiment("ps_e23").data["neck_ratio"]
    np.testing.assert_allclose(neck["time_s"], times, rtol=1e-11)
    np.testing.assert_allclose(neck["experiment"], values, rtol=1e-11)
    # the calibration never saw ps_e23: its predictive table holds the other four energies only
    pred = pd.read_csv(root / "results/ps_joint_kinetic_without_e23/predictive.csv")
    assert set(pred["dataset"]) == {"ps_e19", "ps_e21", "ps_e25", "ps_e27"}
    cmp = pd.read_csv(root / "results/model_comparison.csv").set_index("case")
    assert list(cmp.columns[:8]) == ["model", "population", "n_parameters", "n_experiments", "log_evidence",
                                     "mc_error", "log_evidence_neck", "mc_error_neck"]
    assert cmp.loc["ps_joint_kinetic", "n_experiments"] == 5
    assert cmp.loc["ps_joint_kinetic_without_e23", "n_experiments"] == 4
    rmse = float(np.sqrt(np.mean((neck["q50"] - neck["experiment"]) ** 2)))
    quantile = neck["rmse_quantile"].iloc[0]
    assert 0.0 <= quantile <= 1.0 and (neck["rmse_ratio_q05"] < neck["rmse_ratio_q95"]).all()
    for name in cmp.index:
        assert cmp.loc[name, "holdout_rmse"] == pytest.approx(rmse, rel=1e-9)
        assert cmp.loc[name, "holdout_rmse_quantile"] == pytest.approx(quantile, rel=1e-9)
        assert cmp.loc[name, "model"] == "kinetic" and cmp.loc[name, "holdout_experiments"] == "ps_e23"


def test_comparison_overlay_lists_both_models_and_every_holdout():
    res = snakemake("-n", "--forceall", "--configfile", "config/comparison.yaml")
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    counts = _job_counts(out)
    # hold-outs: the PS kinetic joint case's 5, the pooled PA12 replicates' 4, the pooled PS case's 5
    assert counts["holdout"] == str(5 + 4 + 5) and counts["model_comparison"] == "1"
    assert counts["predict"] == "2"  # the pooled cases' pairs never measured
    # PA12 x2 laws, PS 5 energies x2, two joints, 5 hold-outs; pooled PA12 + 4, pooled PS + 5;
    # the pooled aged PA12 pairs
    assert counts["calibrate"] == str(2 + 2 * 5 + 2 + 5 + 5 + 6 + 1)


TWO_ITERATIONS = TINY + ("--config", "cases=[ps_e19]", "iterations=2")  # prior draws, then a proposal


@pytest.fixture(scope="module")
def figureless_run(tmp_path_factory):
    """``TWO_ITERATIONS`` run with matplotlib unimportable (``--keep-going``): the project and
    what snakemake returned. The tests work on copies or read it."""
    root = copy_repo(tmp_path_factory.mktemp("figureless") / "project")
    broken = root.parent / "no_matplotlib/matplotlib"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise ImportError('matplotlib is broken here')\n")
    path = os.pathsep.join(filter(None, [str(broken.parent), os.environ.get("PYTHONPATH")]))
    res = snakemake(*TWO_ITERATIONS, "--cores", "2", "--keep-going", cwd=root, env={"PYTHONPATH": path})
    return root, res


@pytest.mark.slow
def test_a_failed_figure_loses_no_table(figureless_run, tmp_path):
    """The figures are jobs of their own: with matplotlib unimportable every table job still
    succeeds (none imports it), each figure job fails, and once matplotlib is back only the
    figures are drawn, the tables left as they were."""
    original, res = figureless_run
    assert res.returncode != 0, res.stdout[-3000:]
    root = tmp_path / "project"
    shutil.copytree(original, root, symlinks=True)  # file times kept
    assert "matplotlib is broken here" in (root / "logs/plot_case/ps_e19.log").read_text()
    tables = [f"results/ps_e19/{name}" for name in CASE_FILES if not name.startswith("plots/")]
    tables += [f"results/subsets/ps_e19/{name}" for name in ("table5.csv", "parameters_vs_energy.csv",
                                                             "model_comparison.csv")]
    for name in tables:
        assert (root / name).is_file(), name
    assert not list(root.glob("results/**/*.png"))
    before = _snapshot(root, tables)
    dry = snakemake(*TWO_ITERATIONS, "-n", cwd=root)
    assert _changed_jobs(dry.stdout + dry.stderr) == {"plot_case": "1", "plot_summary": "1"}, dry.stdout[-3000:]
    again = snakemake(*TWO_ITERATIONS, "--cores", "2", cwd=root)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert _snapshot(root, tables) == before
    for name in CASE_FILES:
        assert (root / "results/ps_e19" / name).is_file(), name
    assert (root / "results/subsets/ps_e19/summary.png").is_file()


def _tables(root: Path, case: str) -> dict:
    """The result tables of a case, without wall-clock columns; its Table 5 rows from the run's
    summary (``results/subsets/<case>/`` for a run of that case alone)."""
    out = {}
    for name in ("posterior_summary.csv", "predictive.csv", "iterations.csv", "samples.csv",
                 "evidence.csv", "correlation.csv"):
        frame = pd.read_csv(root / "results" / case / name)
        out[name] = frame.drop(columns=[c for c in frame.columns if "wall" in c or "seconds" in c])
    alone = root / f"results/subsets/{case}/table5.csv"  # --config cases=[case]
    table5 = pd.read_csv(alone if alone.is_file() else root / "results/table5.csv")
    out["table5.csv"] = table5[table5["case"] == case].reset_index(drop=True)
    return out


@pytest.mark.slow
def test_split_run_on_cluster_profile_equals_local_run(figureless_run, tmp_path):
    """batch_size splits every iteration into propose / dem_batch / analyse jobs submitted through
    the cluster-generic executor; the tables equal those of the one-job-per-case run bit for bit
    (:func:`figureless_run`: its table jobs all succeeded)."""
    local, _ = figureless_run
    split = copy_repo(tmp_path / "split")
    res = snakemake(*TWO_ITERATIONS, "plots=False", "batch_size=4", "--workflow-profile",
                    "profiles/local-cluster", cwd=split, timeout=900)  # the tables only
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    assert any((split / "logs/local-cluster").iterdir())  # jobs went through the executor
    assert len(list((split / "results/ps_e19/steps/000").glob("batch_*.h5"))) == 2
    expect, got = _tables(local, "ps_e19"), _tables(split, "ps_e19")
    for name in expect:
        pd.testing.assert_frame_equal(got[name], expect[name], check_exact=True, obj=name)


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_equals_uninterrupted_run_on_other_core_count(tiny_run, tmp_path):
    """A run of one case killed (SIGKILL, the whole job tree) inside its filter on two cores
    resumes on one core from its store without redoing finished iterations; its tables equal those
    of the uninterrupted two-core run of every case (:func:`tiny_run`)."""
    import signal
    import time

    args = TINY + ("--config", "cases=[ps_e19]", "plots=False")  # the tables (figures: their own test)
    reference, _ = tiny_run

    root = copy_repo(tmp_path / "killed")
    proc = subprocess.Popen(SNAKEMAKE + list(args) + ["--cores", "2"], cwd=root, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    store = root / "results/ps_e19/store"
    deadline = time.time() + 300
    while (not list(store.glob("*/iteration_002.h5")) and proc.poll() is None
           and time.time() < deadline):
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    (first,) = store.glob("*/iteration_000.h5")
    stamp = first.stat().st_mtime_ns
    assert not (root / "results/subsets/ps_e19/table5.csv").exists()
    unlock = snakemake(*args, "--unlock", cwd=root)  # a killed run leaves its lock behind
    assert unlock.returncode == 0, unlock.stderr[-2000:]
    resumed = snakemake(*args, "--cores", "1", cwd=root)
    assert resumed.returncode == 0, resumed.stdout[-3000:] + resumed.stderr[-3000:]
    assert first.stat().st_mtime_ns == stamp, "finished work was redone"
    expect, got = _tables(reference, "ps_e19"), _tables(root, "ps_e19")
    for name in expect:
        pd.testing.assert_frame_equal(got[name], expect[name], check_exact=True, obj=name)


@pytest.mark.slow
def test_failing_case_fails_its_job_readably_and_keeps_other_results(figureless_run, tmp_path):
    """A case refused inside its job fails that job with the reason in its log; the other case's
    tables stay as they were and its pending jobs (here its figures) still run."""
    import yaml

    root = tmp_path / "project"
    shutil.copytree(figureless_run[0], root, symlinks=True)  # ps_e19's tables, no figures yet
    # a case whose time step exceeds the explicit stability limit: refused inside its job
    doc = yaml.safe_load((root / "config/cases/ps_e19.yaml").read_text())
    doc["name"] = "ps_bad_dt"
    doc["integration"]["time_step_s"] = 5e-3
    (root / "config/cases/ps_bad_dt.yaml").write_text(yaml.safe_dump(doc))
    tables = [f"results/ps_e19/{name}" for name in CASE_FILES if not name.startswith("plots/")]
    before = _snapshot(root, tables)
    res = snakemake(*TINY, "--config", "cases=[ps_e19,ps_bad_dt]", "iterations=2", "--cores", "2",
                    "--keep-going", cwd=root)
    assert res.returncode != 0
    text = (root / "logs/calibrate/ps_bad_dt.log").read_text()
    assert "stability limit" in text and "ps_bad_dt" in text and "Traceback" in text
    assert _snapshot(root, tables) == before  # the other case's results kept, not redone
    for name in CASE_FILES:
        assert (root / "results/ps_e19" / name).is_file(), name  # and its figures drawn
    assert not (root / "results/ps_bad_dt/posterior_summary.csv").exists()


def test_table5_energy_of_joint_case_parameters():
    from sintercal.config import load_case
    from sintercal.io.tables import table5_rows

    case = load_case(REPO / "config/cases/ps_joint.yaml")
    names = [p.name for p in case.parameters]
    post = pd.DataFrame({"parameter": names, "unit": "-", "mean": 1.0, "std": 0.1, "q05": 0.9,
                         "q50": 1.0, "q95": 1.1, "best": 1.0})
    rows = table5_rows(case, post).set_index("parameter")["energy_uJ"]
    assert rows["fluidity_e19"] == pytest.approx(19.0) and rows["fluidity_e27"] == pytest.approx(27.0)
    assert np.isnan(rows["surface_tension"])  # shared by all five energies
    one = load_case(REPO / "config/cases/ps_e23.yaml")
    post1 = post.iloc[[5]].copy()
    assert table5_rows(one, post1)["energy_uJ"].iloc[0] == pytest.approx(23.0)


def _changed_jobs(out):
    """Job counts of a dry run, without the `all` target."""
    return {k: v for k, v in _job_counts(out).items() if k not in ("all", "total")}


def _assert_reruns_one_case(dry):
    """A dry run that would rerun one calibration, its figures and the summaries, nothing else."""
    assert dry.returncode == 0, dry.stderr[-3000:]
    assert _changed_jobs(dry.stdout + dry.stderr) == {
        "calibrate": "1", "plot_case": "1", "summarize": "1", "plot_summary": "1",
        "model_comparison": "1"}, dry.stdout[-3000:]


def _snapshot(root: Path, paths) -> dict:
    return {p: ((root / p).read_bytes(), (root / p).stat().st_mtime_ns) for p in paths}


PROGRESS = re.compile(r"^ps_e19 iteration \d+ of at most 8: beta [0-9.e+-]+, ESS [0-9.]+, pooled "
                      r"ESS \d+/12; [0-9.]+ s, [0-9.]+ s so far; (ETA ~\d+ s \(~\d+ more "
                      r"iterations?\)|converged|stopped: iterations cap reached)$", re.M)


@pytest.mark.slow
def test_workflow_reruns_exactly_what_changed(tiny_run, tmp_path):
    """A subset run keeps the full run's summaries; a seventh case adds its own jobs only; an
    edited energy, material or temperature observable reruns the calibration, which then starts a
    new store and gives the tables of a fresh run; the terminal shows one line per iteration."""
    root, out = finished_copy(tiny_run, tmp_path / "project")
    # progress on the terminal: the first and the last iteration at least, in one line each; the
    # full INFO lines stay in the log file
    lines = PROGRESS.findall(out)
    iterations = pd.read_csv(root / "results/ps_e19/iterations.csv")
    assert 2 <= len(lines) <= len(iterations), out[-4000:]
    assert lines[-1] == ("converged" if iterations["converged"].iloc[-1]
                         else "stopped: iterations cap reached")
    assert "INFO sintercal.pipeline: ps_e19 iteration" not in out
    assert "INFO sintercal.pipeline: ps_e19 iteration" in (root / "logs/calibrate/ps_e19.log").read_text()

    summaries = ("results/table5.csv", "results/model_comparison.csv", "results/summary.png")
    before = _snapshot(root, summaries)
    tables = {n: (root / "results/ps_e19" / n).read_bytes() for n in CASE_FILES if n.endswith(".csv")}
    subset = snakemake(*TINY, "--config", "cases=[ps_e19]", "--cores", "2", cwd=root)
    assert subset.returncode == 0, subset.stderr[-3000:]
    assert _changed_jobs(subset.stdout + subset.stderr) == {"summarize": "1", "plot_summary": "1",
                                                            "model_comparison": "1"}
    t5 = pd.read_csv(root / "results/subsets/ps_e19/table5.csv")
    assert set(t5["case"]) == {"ps_e19"} and (root / "results/subsets/ps_e19/summary.png").is_file()
    assert _snapshot(root, summaries) == before  # the full run's summaries untouched
    dry = snakemake(*TINY, "-n", cwd=root)
    assert dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr, dry.stdout[-3000:]

    # a third case of a law already warmed and a material already traced: its jobs and the summaries
    doc = (root / "config/cases/ps_e19.yaml").read_text().replace("name: ps_e19", "name: ps_e19_copy")
    (root / "config/cases/ps_e19_copy.yaml").write_text(doc)
    (root / "config/three.yaml").write_text("cases: [pa12_e192, ps_e19, ps_e19_copy]\n")
    more = snakemake(*TINY, "config/three.yaml", "-n", cwd=root)
    _assert_reruns_one_case(more)

    # the material file is an input of the cases made of it; temperature_observable a parameter
    material = root / "config/materials/ps.yaml"
    text = material.read_text()
    material.write_text(text.replace("heat_capacity_J_kgK: 1320.0", "heat_capacity_J_kgK: 2640.0"))
    dry = snakemake(*TINY, "-n", cwd=root)
    _assert_reruns_one_case(dry)
    assert "config/materials/ps.yaml" in dry.stdout + dry.stderr
    material.write_text(text)
    os.utime(material, ns=(0, 0))  # as old as before the edit
    dry = snakemake(*TINY, "--config", "temperature_observable=max", "-n", cwd=root)
    assert _changed_jobs(dry.stdout + dry.stderr)["calibrate"] == "2", dry.stdout[-3000:]
    (root / "config/rays.yaml").write_text("raytrace: {n_rays: 1500}\n")  # new tables: new inputs
    dry = snakemake(*TINY, "config/rays.yaml", "-n", cwd=root)
    assert _changed_jobs(dry.stdout + dry.stderr) == {
        "absorption": "2", "calibrate": "2", "plot_case": "2", "summarize": "1", "plot_summary": "1",
        "model_comparison": "1"}, dry.stdout[-3000:]

    # an edited energy: the case reruns (not the warm-up, not the trace), in a new store, and
    # its tables are those of a fresh project with that energy
    case = root / "config/cases/ps_e19.yaml"
    original = case.read_text()
    case.write_text(original.replace("energy_J: 19.0e-6", "energy_J: 38.0e-6"))
    dry = snakemake(*TINY, "-n", cwd=root)
    _assert_reruns_one_case(dry)
    tables_only = ("--config", "plots=False")  # what this test compares (figures: their own tests)
    edited = snakemake(*TINY, *tables_only, "--cores", "2", cwd=root)
    assert edited.returncode == 0, edited.stderr[-3000:]
    log = (root / "logs/calibrate/ps_e19.log").read_text()
    assert "new store" in log and "energy_J" in log, log[:3000]
    assert len(list((root / "results/ps_e19/store").glob("*/run.h5"))) == 2
    for name in ("posterior_summary.csv", "predictive.csv", "samples.csv", "iterations.csv"):
        assert (root / "results/ps_e19" / name).read_bytes() != tables[name], name
    fresh = copy_repo(tmp_path / "fresh")
    (fresh / "config/cases/ps_e19.yaml").write_text(case.read_text())
    res = snakemake(*TINY, "--config", "cases=[ps_e19]", "plots=False", "--cores", "2", cwd=fresh)
    assert res.returncode == 0, res.stderr[-3000:]
    for name in ("posterior_summary.csv", "predictive.csv", "samples.csv", "energy.csv", "rmse.csv"):
        assert (root / "results/ps_e19" / name).read_bytes() == (fresh / "results/ps_e19" / name).read_bytes(), name

    # back to the old energy: the old store's key again, its iterations read back, not recomputed
    case.write_text(original)
    back = snakemake(*TINY, *tables_only, "--cores", "2", cwd=root)
    assert back.returncode == 0, back.stderr[-3000:]
    assert "new store" not in (root / "logs/calibrate/ps_e19.log").read_text()
    for name in ("posterior_summary.csv", "predictive.csv", "samples.csv"):
        assert (root / "results/ps_e19" / name).read_bytes() == tables[name], name
