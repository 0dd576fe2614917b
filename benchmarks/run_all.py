"""Regenerate every benchmark table and chart in one command (budget: 10 minutes on the 2-core machine).

Each benchmark runs in its own process (fresh imports, single-threaded BLAS, its own numba threads)
in the mode that fits the budget (``--quick`` where a script has one); the figures quoted in the
``benchmarks/*.md`` summaries come from the full modes unless a summary says otherwise.

Usage::

    python benchmarks/run_all.py [--only engine_fidelity posterior_coverage ...] [--full]

Writes every benchmark's CSV and PNG under ``benchmarks/out/`` and ``benchmarks/out/run_all.csv``
(script, arguments, wall time, exit status, outputs); with ``--full`` it also copies the charts the
README shows to ``docs/figures/``.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"
FIGURES = HERE.parent / "docs" / "figures"
#: charts the README shows: copied to docs/figures/ (tracked) after a successful run
KEY_CHARTS = ("engine_fidelity.png", "coverage.png", "reference_posterior.png", "fit_limits.png",
              "ps_neck_laws.png")

#: (name, script, arguments in the 10-minute mode, arguments with --full, charts it writes)
BENCHMARKS = [
    ("engine_fidelity", "engine_fidelity.py", ["--quick"], [], ["engine_fidelity.png"]),
    ("engine_speed", "engine.py", ["--quick"], [], ["engine.png"]),
    ("optics", "optics.py", ["--quick"], [], ["optics_convergence.png"]),
    ("filter", "filter.py", ["--runs", "2"], ["--runs", "10"], ["filter.png"]),
    ("posterior_coverage", "posterior_coverage.py", ["--replicates", "40"], [], ["coverage.png"]),
    ("evidence_error", "evidence_error.py", ["--seeds", "10"], [], ["evidence_error.png"]),
    ("seed_spread", "seed_spread.py", [], [], ["seed_spread.png"]),
    ("spread_tail", "spread_tail.py", [], [], ["spread_tail.png"]),
    ("reference_posterior", "reference_posterior.py", [], [], ["reference_posterior.png"]),
    ("fit_limits", "fit_limits.py", ["--quick"], [], ["fit_limits.png"]),
    ("kinetic_speed", "kinetic.py", ["--quick"], [], ["kinetic.png"]),
    ("ps_neck_laws", "ps_neck_laws.py", ["--quick"], [], ["ps_neck_laws.png"]),
    ("pa12_replicate_fits", "pa12_replicate_fits.py", [], [], ["pa12_replicate_fits.png"]),
    ("pipeline", "pipeline.py", ["--baseline", "92828ee", "--configfile", "config/test.yaml"],
     ["--baseline", "92828ee"], ["pipeline.png"]),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="run just these benchmarks (names as in the table)")
    ap.add_argument("--full", action="store_true", help="the full modes (tens of minutes)")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               MPLBACKEND="Agg")
    rows, start_all = [], time.perf_counter()
    for name, script, quick, full, charts in BENCHMARKS:
        if args.only and name not in args.only:
            continue
        extra = full if args.full else quick
        cmd = [sys.executable, str(HERE / script), *extra]
        print(f"[run_all] {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        log = OUT / f"run_all_{name}.log"
        with open(log, "w") as fh:
            rc = subprocess.call(cmd, cwd=HERE.parent, env=env, stdout=fh, stderr=subprocess.STDOUT)
        wall = time.perf_counter() - t0
        missing = [c for c in charts if not (OUT / c).exists() or (OUT / c).stat().st_mtime < time.time() - wall - 5]
        status = "ok" if rc == 0 and not missing else f"FAILED (exit {rc}{', no ' + ', '.join(missing) if missing else ''})"
        print(f"[run_all] {name}: {status} in {wall:.0f} s (log {log.relative_to(HERE.parent)})", flush=True)
        rows.append({"benchmark": name, "command": " ".join([script, *extra]), "wall_s": round(wall, 1),
                     "status": status, "charts": " ".join(charts)})
        if status == "ok" and args.full:  # the README shows the full runs' charts
            for chart in charts:
                if chart in KEY_CHARTS:
                    FIGURES.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(OUT / chart, FIGURES / chart)
    total = time.perf_counter() - start_all
    with open(OUT / "run_all.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["benchmark"])
        w.writeheader()
        w.writerows(rows)
    print(f"[run_all] total {total:.0f} s; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"table {OUT / 'run_all.csv'}")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
