"""A finished case's outputs rewritten from its store: this checkout against another commit.

The second half of a calibrate job (:func:`sintercal.pipeline.write_case_outputs`: the tables,
``calibration.h5`` and ``posterior.nc`` from the filter's store) is most of a long pooled case's
time after its filter. The script calibrates ``--case`` once, in a fresh clone of this checkout
(``snakemake --until calibrate`` with ``--configfile``), then rewrites that case's outputs from the
same store with each commit's library, in a fresh process each, alternating the commits
``--repeats`` times so that both see the same machine (single-threaded BLAS, as a workflow job).
Each run's tables are hashed: ``iterations.csv`` without its ``wall_time_s`` column, which the
store does not fix, and ``posterior.nc`` is not compared (it records when it was written).

Writes ``benchmarks/out/case_outputs.csv`` (``ref, commit, repeat, seconds, tables_sha256``) and
``case_outputs.png``; prints each commit's runs, the ratio of the medians and whether the tables
are equal.

    python benchmarks/case_outputs.py --baseline fb50929
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
#: output key -> file name, as the calibrate rule names them (workflow/rules/common.smk)
OUTPUTS = {"h5": "calibration.h5", "iterations": "iterations.csv", "posterior": "posterior_summary.csv",
           "predictive": "predictive.csv", "samples": "samples.csv", "rmse": "rmse.csv",
           "correlation": "correlation.csv", "evidence": "evidence.csv", "energy": "energy.csv",
           "netcdf": "posterior.nc"}
SINGLE_THREAD = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def worker(run_dir: str, case: str, configfile: str | None, out_dir: str) -> dict:
    """Rewrite ``case``'s outputs from its store under ``run_dir`` into ``out_dir``; seconds and a
    hash of the tables."""
    import pandas as pd
    import yaml

    from sintercal.calibration import DirectoryStore
    from sintercal.io.seeds import case_seed
    from sintercal.pipeline import _problem, write_case_outputs

    run = Path(run_dir)
    cfg = yaml.safe_load((run / "config" / "config.yaml").read_text())
    if configfile:
        cfg.update(yaml.safe_load((run / configfile).read_text()))
    stores = sorted((run / "results" / case / "store").iterdir())
    if len(stores) != 1:
        raise SystemExit(f"{run}/results/{case}/store: expected one store, found {len(stores)}")
    traces = sorted((run / "results" / "materials").glob("*/*/absorption_fit.h5"))
    if len(traces) != 1:  # the clone ran this case alone: its material's one trace
        raise SystemExit(f"{run}/results/materials: expected one absorption table, found {len(traces)}")
    absorption = traces[0]
    problem = _problem(run / cfg["case_dir"] / f"{case}.yaml", cfg["filter"])
    out = {k: str(Path(out_dir) / name) for k, name in OUTPUTS.items()}
    t0 = time.perf_counter()
    write_case_outputs(*problem, DirectoryStore(stores[0]), out, workflow_config=cfg, seed=cfg["seed"],
                       root_seed=case_seed(cfg["seed"], case), raytrace_path=absorption.parent / "raytrace.h5",
                       absorption_path=absorption, table_points=cfg["raytrace"]["table_points"],
                       max_iterations=cfg["iterations"])
    seconds = time.perf_counter() - t0
    h = hashlib.sha256()
    for key, name in sorted(OUTPUTS.items()):
        if not name.endswith(".csv"):
            continue
        table = pd.read_csv(out[key])
        if key == "iterations":
            table = table.drop(columns=["wall_time_s"])
        h.update(name.encode())
        h.update(table.to_csv(index=False, float_format="%.17g").encode())
    return {"seconds": seconds, "tables_sha256": h.hexdigest()}


def _library(ref: str, dst: Path) -> str:
    """``ref``'s ``src/`` unpacked under ``dst``; its short commit."""
    dst.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", ref, "src"], cwd=REPO, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dst)], input=archive, check=True)
    return subprocess.run(["git", "rev-parse", "--short", ref], cwd=REPO, check=True, capture_output=True,
                          text=True).stdout.strip()


def _calibrate(case: str, configfile: str | None, run: Path) -> None:
    """The case calibrated by the workflow in a fresh clone of this checkout's HEAD."""
    subprocess.run(["git", "clone", "-q", str(REPO), str(run)], check=True)
    extra = ["--configfile", configfile] if configfile else []
    env = dict(os.environ, PYTHONPATH=str(run / "src"), **SINGLE_THREAD)
    res = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *extra, "--config",
                          f"cases=[{case}]", "plots=False", "--until", "calibrate", "-q"],
                         cwd=run, env=env, capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"calibrating {case} failed:\n{(res.stdout + res.stderr)[-3000:]}")


def plot(table, path, case):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from charts import save_chart

    fig, ax = plt.subplots(figsize=(5.0, 3.2))
    refs = list(dict.fromkeys(table["ref"]))
    for k, ref in enumerate(refs):
        s = table[table["ref"] == ref]["seconds"]
        ax.scatter([k] * len(s), s, color=f"C{k}", zorder=3)
        ax.bar(k, s.median(), color=f"C{k}", alpha=0.4, label=f"{ref} (median {s.median():.1f} s)")
    ax.set_xticks(range(len(refs)), refs)
    ax.set_ylabel("outputs from the store [s]")
    ax.set_title(f"{case}: tables from a finished store", fontsize=9)
    ax.legend(fontsize=8)
    save_chart(fig, path)


def main(argv=None):
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="the commit to compare with")
    ap.add_argument("--case", default="ps_joint_kinetic_pooled_without_e23")
    ap.add_argument("--configfile", default="config/comparison.yaml",
                    help="the overlay the case is calibrated with ('' for none)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--worker", nargs=4, metavar=("RUN", "CASE", "CONFIGFILE", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        run, case, configfile, out = args.worker
        print(json.dumps(worker(run, case, configfile or None, out)))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    refs = ["HEAD", args.baseline]
    rows = []
    with tempfile.TemporaryDirectory(prefix="sintercal-outputs-") as tmp:
        tmp = Path(tmp)
        run = tmp / "run"
        print(f"calibrating {args.case} in a fresh clone of HEAD ...", flush=True)
        _calibrate(args.case, args.configfile or None, run)
        commits = {ref: _library(ref, tmp / f"lib{k}") for k, ref in enumerate(refs)}
        for repeat in range(args.repeats):
            for k, ref in enumerate(refs):  # alternate, so both commits see the same load
                out = tmp / f"out{k}_{repeat}"
                out.mkdir()
                env = dict(os.environ, PYTHONPATH=str(tmp / f"lib{k}" / "src"), **SINGLE_THREAD)
                res = subprocess.run([sys.executable, __file__, "--baseline", args.baseline, "--worker", str(run),
                                      args.case, args.configfile or "", str(out)],
                                     env=env, capture_output=True, text=True)
                if res.returncode:
                    raise SystemExit(f"{ref}: rewriting the outputs failed:\n{res.stderr[-3000:]}")
                row = json.loads(res.stdout.strip().splitlines()[-1])
                row.update(ref=ref, commit=commits[ref], repeat=repeat, load=round(os.getloadavg()[0], 2))
                rows.append(row)
                print(f"{ref} ({commits[ref]}) repeat {repeat}: {row['seconds']:.1f} s, load {row['load']}",
                      flush=True)
    table = pd.DataFrame(rows)[["ref", "commit", "repeat", "seconds", "load", "tables_sha256"]]
    table.to_csv(args.out / "case_outputs.csv", index=False)
    plot(table, args.out / "case_outputs.png", args.case)
    med = table.groupby("ref", sort=False)["seconds"].median()
    same = table["tables_sha256"].nunique() == 1
    print(table.drop(columns="tables_sha256").to_string(index=False))
    print(f"ratio of the medians HEAD / {args.baseline}: {med['HEAD'] / med[args.baseline]:.2f}; "
          f"tables {'equal' if same else 'DIFFER'} across every run")


if __name__ == "__main__":
    main()
