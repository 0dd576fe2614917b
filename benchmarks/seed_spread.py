"""Are a measured case's stated Monte-Carlo errors the spread one sees between seeds?

``evidence_error.py`` asks this of log Z on problems with an exact evidence and on ``ps_e23``.
This script asks it of everything ``table5.csv`` and ``model_comparison.csv`` state with an error,
on shipped cases: each ``--cases`` case is calibrated to its posterior ``--seeds`` times with
independent root seeds (the workflow's filter settings, the case's own ``filter:`` block, at most
``--iterations`` iterations), and every estimate that carries a stated error (each parameter's
mean, q05, q50 and q95 with ``*_se``, log Z, and the evidence of the neck series alone) is turned
into leave-one-out z-scores against the other seeds' mean
(``evidence_error.leave_one_out_z``). A stated error is the error one sees when the z-scores'
standard deviation lies in [0.5, 2].

Writes ``benchmarks/out/seed_spread.csv`` (one row per case, seed and estimate) and
``seed_spread_summary.csv`` (per case and estimate: the seeds' SD, the mean stated error, the
z-scores' SD) and ``seed_spread.png``; prints the summary.

    python benchmarks/seed_spread.py                       # ps_e21_kinetic, ps_e27_kinetic, 10 seeds
    python benchmarks/seed_spread.py --cases ps_e23 --seeds 12
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402
from evidence_error import leave_one_out_z  # noqa: E402

OUT = ROOT / "benchmarks" / "out"
STATISTICS = ("mean", "q05", "q50", "q95")


def calibrate(case_name: str, seed: int, filter_cfg: dict, iterations: int) -> list[dict]:
    """One calibration of ``case_name`` with root seed ``seed``: a row per estimate with its
    stated error."""
    from sintercal.calibration import IterativeFilter, pooled
    from sintercal.io.absorption import absorption_table
    from sintercal.outputs import neck_evidence
    from sintercal.pipeline import _problem
    from sintercal.scenes import build_model

    case, space, obs, settings = _problem(ROOT / "config" / "cases" / f"{case_name}.yaml", filter_cfg)
    model = build_model(case, absorption_table(case))
    t0 = time.perf_counter()
    records = [r for r in IterativeFilter(space, obs, settings, seed=seed).run(model, iterations) if r.analysed]
    last = records[-1]
    base = {"case": case_name, "seed": seed, "iterations": len(records), "converged": bool(last.converged),
            "wall_s": round(time.perf_counter() - t0, 1)}
    rows = [dict(base, estimate="log_evidence", value=last.log_evidence, stated_error=last.log_evidence_se)]
    neck = neck_evidence(space, obs, records, last, pooled(records))
    if neck is not None:
        rows.append(dict(base, estimate="log_evidence_neck", value=neck[1], stated_error=neck[2]))
    post = last.posterior
    for j, name in enumerate(space.names):
        for stat in STATISTICS:
            rows.append(dict(base, estimate=f"{stat}_{name}", value=float(getattr(post, stat)[j]),
                             stated_error=float(getattr(post, f"{stat}_se")[j])))
    return rows


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (case, estimate), g in runs.groupby(["case", "estimate"], sort=False):
        z = leave_one_out_z(g["value"], g["stated_error"])
        rows.append({"case": case, "estimate": estimate, "seeds": len(g),
                     "sd_between_seeds": float(g["value"].std(ddof=1)),
                     "mean_stated_error": float(g["stated_error"].mean()),
                     "z_sd": float(np.std(z, ddof=1)), "z_max": float(np.max(np.abs(z))),
                     "honest": bool(0.5 <= np.std(z, ddof=1) <= 2.0)})
    return pd.DataFrame(rows)


def plot(summary: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    cases = list(dict.fromkeys(summary["case"]))
    fig, axes = plt.subplots(1, len(cases), figsize=(6.5 * len(cases), 0.28 * summary.groupby("case").size().max() + 1.5),
                             squeeze=False)
    for ax, case in zip(axes[0], cases):
        g = summary[summary["case"] == case].reset_index(drop=True)
        ax.barh(g.index, g["z_sd"], color=np.where(g["honest"], "C0", "C3"))
        ax.axvspan(0.5, 2.0, color="0.9", zorder=0, label="honest: SD of z in [0.5, 2]")
        ax.set_yticks(g.index, g["estimate"], fontsize=7)
        ax.set_xscale("log")
        ax.set_xticks([0.5, 1, 2, 5, 10], ["0.5", "1", "2", "5", "10"])  # not powers of ten
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set(xlabel="SD of the leave-one-out z-scores", title=f"{case}: {int(g['seeds'].iloc[0])} seeds")
        ax.invert_yaxis()
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("Stated Monte-Carlo errors against the spread between seeds", fontsize=10)
    save_chart(fig, path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="+", default=["ps_e21_kinetic", "ps_e27_kinetic"])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=250, help="the comparison config's cap")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    if args.seeds < 3:
        parser.error("--seeds: at least 3 (z-scores against the other seeds' mean)")
    from sintercal.io.seeds import case_seed

    filter_cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["filter"]
    rows = []
    for case in args.cases:
        for s in range(args.seeds):
            got = calibrate(case, case_seed(s, case), filter_cfg, args.iterations)
            rows += got
            print(f"{case} seed {s}: {got[0]['iterations']} iterations, {got[0]['wall_s']} s, "
                  f"log Z {got[0]['value']:.2f} ± {got[0]['stated_error']:.2f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    runs = pd.DataFrame(rows)
    runs.to_csv(args.out / "seed_spread.csv", index=False)
    summary = summarise(runs)
    summary.to_csv(args.out / "seed_spread_summary.csv", index=False)
    plot(summary, args.out / "seed_spread.png")
    with pd.option_context("display.width", 160, "display.max_rows", 500):
        print(summary.round(4).to_string(index=False))


if __name__ == "__main__":
    main()
