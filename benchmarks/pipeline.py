"""Pipeline wall time from fresh clones: this checkout against another commit, side by side.

For each commit (``--refs``, default ``HEAD`` and ``--baseline``) the script clones the repository
into a temporary directory, and runs, alternating the commits so that both see the same machine:

* **cold**: ``snakemake --cores C`` with an empty ``results/`` and empty numba and absorption caches
  (``NUMBA_CACHE_DIR``, ``XDG_CACHE_HOME``, ``SINTERCAL_CACHE`` point at fresh folders), what a
  newcomer's first run costs;
* **warm**: ``results/`` deleted, caches kept (a second calibration on the same machine).

Each clone runs its own library (``PYTHONPATH=<clone>/src``); the Python packages are the
installed ones. The load average before and after every run is recorded: the machine is shared.

After each run the clone's ``results/`` is deleted (a long config writes gigabytes), its tables
(every ``*.csv``) first copied to ``--keep-tables DIR/<ref>-<mode>-<repeat>/`` where that is given,
for comparing the commits' results.

Writes ``benchmarks/out/pipeline.csv`` (``ref, commit, mode, cores, n_jobs, wall_s, cpu_s, load_before,
load_after, returncode``) and ``pipeline.png``; prints the table and the wall-time ratios.

    python benchmarks/pipeline.py --baseline 92828ee          # the default run, both commits
    python benchmarks/pipeline.py --baseline 92828ee --configfile config/test.yaml   # tiny
    python benchmarks/pipeline.py --baseline 28b661e --configfile config/comparison.yaml \
        --modes cold --out benchmarks/out/comparison                                 # long
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"


def clone(ref: str, dst: Path) -> str:
    subprocess.run(["git", "clone", "-q", str(REPO), str(dst)], check=True)
    subprocess.run(["git", "checkout", "-q", ref], cwd=dst, check=True)
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=dst, check=True,
                          capture_output=True, text=True).stdout.strip()


def run_once(root: Path, caches: Path, cores: int, extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root / "src"), NUMBA_CACHE_DIR=str(caches / "numba"),
               XDG_CACHE_HOME=str(caches / "xdg"), SINTERCAL_CACHE=str(caches / "sintercal"))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    shutil.rmtree(root / "results", ignore_errors=True)
    shutil.rmtree(root / ".snakemake", ignore_errors=True)
    load_before = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(cores), *extra],
                         cwd=root, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = res.stdout + res.stderr
    done = re.findall(r"(\d+) of (\d+) steps \(100%\) done", out)
    return {"cores": cores, "n_jobs": int(done[-1][1]) if done else None, "wall_s": round(wall, 1),
            "cpu_s": round((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), 1),
            "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2),
            "returncode": res.returncode, "tail": out[-2000:] if res.returncode else ""}


def keep_tables(results: Path, keep: Path | None, label: str) -> None:
    """Copy the run's tables under ``keep/label`` (if ``keep``), then delete its results."""
    if keep is not None and results.is_dir():
        for src in results.rglob("*.csv"):
            dst = keep / label / src.relative_to(results)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    shutil.rmtree(results, ignore_errors=True)


def plot(table, path, config):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    modes = list(dict.fromkeys(table["mode"]))
    refs = list(dict.fromkeys(table["ref"]))
    width = 0.8 / len(refs)
    for k, ref in enumerate(refs):
        g = table[table["ref"] == ref].groupby("mode", sort=False)["wall_s"].median()
        ax.bar([modes.index(m) + (k - (len(refs) - 1) / 2) * width for m in g.index], g.values,
               width=width, label=ref)
    ax.set_xticks(range(len(modes)), modes)
    ax.set_ylabel("wall time [s]")
    ax.set_title(f"pipeline of {config} from a fresh clone (median of repeats)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="the commit to compare with (e.g. a tag)")
    ap.add_argument("--refs", nargs="+", default=None, help="default: HEAD and the baseline")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--configfile", default=None, help="a config overlay (e.g. config/test.yaml)")
    ap.add_argument("--modes", nargs="+", choices=("cold", "warm"), default=["cold", "warm"],
                    help="which runs (default both; a long config: cold alone)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--keep-tables", type=Path, default=None,
                    help="copy each run's results/**/*.csv to DIR/<ref>-<mode>-<repeat>/")
    args = ap.parse_args(argv)
    refs = args.refs or ["HEAD", args.baseline]
    extra = ["--configfile", args.configfile] if args.configfile else []
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="sintercal-pipeline-") as tmp:
        tmp = Path(tmp)
        clones = {ref: (tmp / f"clone{k}", tmp / f"cache{k}") for k, ref in enumerate(refs)}
        commits = {ref: clone(ref, path) for ref, (path, _) in clones.items()}
        for repeat in range(args.repeats):
            for mode in args.modes:
                for ref in refs:  # alternate, so both commits see the same load
                    root, caches = clones[ref]
                    if mode == "cold":
                        shutil.rmtree(caches, ignore_errors=True)
                    row = run_once(root, caches, args.cores, extra)
                    row.update(ref=ref, commit=commits[ref], mode=mode, repeat=repeat)
                    rows.append(row)
                    keep_tables(root / "results", args.keep_tables, f"{ref}-{mode}-{repeat}")
                    print(f"{ref} ({commits[ref]}) {mode}: {row['wall_s']} s, {row['n_jobs']} "
                          f"jobs, load {row['load_before']} -> {row['load_after']}"
                          + (f", FAILED:\n{row['tail']}" if row["returncode"] else ""),
                          file=sys.stderr)
    table = pd.DataFrame(rows)[["ref", "commit", "mode", "repeat", "cores", "n_jobs", "wall_s",
                                "cpu_s", "load_before", "load_after", "returncode"]]
    table.to_csv(args.out / "pipeline.csv", index=False)
    plot(table, args.out / "pipeline.png", args.configfile or "the default config")
    print(table.to_string(index=False))
    med = table.groupby(["mode", "ref"])["wall_s"].median().unstack()
    if len(refs) == 2:
        print((med[refs[0]] / med[refs[1]]).rename(f"wall {refs[0]} / {refs[1]}").to_string())
    return table


if __name__ == "__main__":
    main()
