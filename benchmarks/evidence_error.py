"""Is the stated Monte-Carlo error of log Z the error one sees? Reruns with independent seeds.

Three problems with an exact evidence:

* ``linear``: y = a + b x + N(0, 0.05^2), a flat prior on a box (conjugate: log Z in closed form);
* ``hierarchical``: four groups, y_jk = mu + u_j + N(0, 0.1^2), u_j ~ N(0, tau^2) with tau
  calibrated (a pooled problem: 6 parameters; log Z by quadrature over (mu, tau)).
* ``hierarchical_centred``: the same model with centred effects (the groups' mean and effects
  summing to zero, the population mean integrated out: 5 sampled parameters; the same evidence,
  mu being flat where the data put it).

and, with ``--real``, one problem on measured data without an exact evidence:

* ``ps_e23``: the paper model on the PS E23 neck and temperature (fluidity and laser gain
  calibrated, the quasi-static pair; ``benchmarks/reference_posterior.py``'s problem, whose
  dynesty evidence it also states). Its z-scores are taken against the mean of the other seeds,
  ``(log Z_i - mean_-i) / sqrt(err_i^2 + mean_-i(err^2) / (n - 1))``.

(The pooled problem on measured data, two PA12 replicate pairs, is ``pooled_reference.py``'s.)

Each is calibrated to beta = 1 with ``--seeds`` seeds. Per run it records the estimate, the stated
error (the larger of the delta-method error of the pooled weights and the spread of the
per-iteration estimates at beta = 1, ``sintercal.calibration.tempering``) and the delta-method
error alone, and the z-scores ``(log Z - exact) / error`` of both. A stated error is honest when
the z-scores have a standard deviation in [0.5, 2].

Writes ``benchmarks/out/evidence_error.csv`` (one row per run) and ``evidence_error.png``; prints
the per-problem summary.

    python benchmarks/evidence_error.py            # 20 seeds per problem
    python benchmarks/evidence_error.py --seeds 10 # the 10-minute mode of run_all
    python benchmarks/evidence_error.py --real --seeds 10  # ps_e23 on measured data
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402
OUT = ROOT / "benchmarks" / "out"
sys.path.insert(0, str(ROOT / "tests" / "data" / "calibration"))

import hierarchical  # noqa: E402

from sintercal.calibration import Experiment, IterativeFilter, ParameterSpace  # noqa: E402


def linear_problem():
    """y = a + b x + N(0, sigma^2) on 12 points, flat prior: log Z in closed form."""
    n, sigma = 12, 0.05
    x = np.linspace(0.0, 1.0, n)
    y = 0.4 + 1.3 * x + np.random.default_rng(4).normal(0, sigma, n)
    A = np.stack([np.ones_like(x), x], axis=1)
    cov = sigma ** 2 * np.linalg.inv(A.T @ A)
    mean = np.linalg.solve(A.T @ A, A.T @ y)
    resid = y - A @ mean
    log_z = (-np.log(3.0 * 5.0) - 0.5 * n * np.log(2 * np.pi * sigma ** 2)
             - 0.5 * resid @ resid / sigma ** 2 + 0.5 * np.linalg.slogdet(2 * np.pi * cov)[1])
    space = ParameterSpace([{"name": "a", "lower": -1.0, "upper": 2.0},
                            {"name": "b", "lower": -1.0, "upper": 4.0}])
    obs = Experiment("lin", x, ("y",), y, noise={"kind": "fixed", "sigma": sigma})

    def model(theta):
        return {"lin": (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :])}

    return space, [obs], model, float(log_z)


def delta_error(record) -> float:
    """The delta-method relative error of the pooled weights alone (at beta = 1)."""
    w = np.asarray(record.weights, dtype=float)
    return float(np.sqrt(max(np.sum(w * w) - 1.0 / w.size, 0.0)))


def run(name, problem, seed, settings):
    space, obs, model, exact = problem
    t0 = time.perf_counter()
    recs = IterativeFilter(space, obs, settings, seed=seed).run(model, 80)
    last = [r for r in recs if r.analysed][-1]
    return {"problem": name, "seed": seed, "exact_log_z": exact, "log_z": last.log_evidence,
            "stated_error": last.log_evidence_se, "delta_error": delta_error(last),
            "iterations": last.iteration + 1, "converged": bool(last.converged),
            "wall_s": time.perf_counter() - t0}


def leave_one_out_z(log_z, error) -> np.ndarray:
    """z-scores of independent estimates against the mean of the others (no exact value)."""
    x, e = np.asarray(log_z, dtype=float), np.asarray(error, dtype=float)
    n = x.size
    others = (x.sum() - x) / (n - 1)
    var_others = ((e * e).sum() - e * e) / (n - 1) / (n - 1)
    return (x - others) / np.sqrt(e * e + var_others)


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for name, g in runs.groupby("problem", sort=False):
        if g["exact_log_z"].isna().all():  # measured data: against the other seeds
            z = leave_one_out_z(g["log_z"], g["stated_error"])
            zd = leave_one_out_z(g["log_z"], g["delta_error"])
            rows.append({"problem": name, "runs": len(g), "mean_error": float("nan"),
                         "sd_log_z": float(g["log_z"].std(ddof=1)),
                         "mean_stated_error": float(g["stated_error"].mean()),
                         "z_sd_stated": float(np.std(z, ddof=1)), "z_sd_delta": float(np.std(zd, ddof=1)),
                         "z_rms_stated": float(np.sqrt(np.mean(z ** 2))),
                         "z_rms_delta": float(np.sqrt(np.mean(zd ** 2)))})
            continue
        dev = g["log_z"] - g["exact_log_z"]
        rows.append({"problem": name, "runs": len(g), "mean_error": float(dev.mean()),
                     "sd_log_z": float(g["log_z"].std(ddof=1)),
                     "mean_stated_error": float(g["stated_error"].mean()),
                     "z_sd_stated": float((dev / g["stated_error"]).std(ddof=1)),
                     "z_sd_delta": float((dev / g["delta_error"]).std(ddof=1)),
                     "z_rms_stated": float(np.sqrt(np.mean((dev / g["stated_error"]) ** 2))),
                     "z_rms_delta": float(np.sqrt(np.mean((dev / g["delta_error"]) ** 2)))})
    return pd.DataFrame(rows)


def plot(runs: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(runs["problem"]))
    fig, axes = plt.subplots(1, len(names), figsize=(5.5 * len(names), 4.0), squeeze=False)
    for ax, name in zip(axes[0], names):
        g = runs[runs["problem"] == name].reset_index(drop=True)
        dev = g["log_z"] - g["exact_log_z"]
        ax.errorbar(g.index, dev, yerr=g["stated_error"], fmt="o", color="C0", capsize=3,
                    label="estimate ± stated error")
        ax.errorbar(g.index + 0.25, dev, yerr=g["delta_error"], fmt="none", color="C3", capsize=2,
                    label="± delta-method error alone")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set(xlabel="seed", ylabel="log Z − exact", title=name)
        ax.legend(fontsize=8)
    fig.suptitle("Evidence over independent seeds: stated errors against the scatter")
    save_chart(fig, path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="independent seeds per problem")
    parser.add_argument("--real", action="store_true",
                        help="the measured-data problem (ps_e23) instead of the exact ones")
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    if args.real:
        from reference_posterior import build_problem

        space, obs, model, _ = build_problem()
        problems = {"ps_e23": ((space, obs, model, float("nan")),
                               {"n_samples": 80, "posterior_ess": 200})}
    else:
        problems = {
            "linear": (linear_problem(), {"n_samples": 200, "max_num_components": 1, "posterior_ess": 400}),
            "hierarchical": (hierarchical.problem(), {"n_samples": 300, "max_num_components": 2,
                                                      "posterior_ess": 600}),
            "hierarchical_centred": (hierarchical.problem(centred=True),
                                     {"n_samples": 300, "max_num_components": 2, "posterior_ess": 600}),
        }
    rows = []
    for name, (problem, settings) in problems.items():
        if name.startswith("hierarchical"):
            space, obs, model, truth = problem
            problem = (space, obs, model, truth["log_z"])
        for seed in range(args.seeds):
            rows.append(run(name, problem, seed, settings))
            print(f"{name} seed {seed}: log Z {rows[-1]['log_z']:.4f} ± {rows[-1]['stated_error']:.4f} "
                  f"(delta {rows[-1]['delta_error']:.4f}), exact {rows[-1]['exact_log_z']:.4f}", flush=True)
    runs = pd.DataFrame(rows)
    stem = "evidence_error_real" if args.real else "evidence_error"
    runs.to_csv(OUT / f"{stem}.csv", index=False, float_format="%.6g")
    table = summarise(runs)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    table.to_csv(OUT / f"{stem}_summary.csv", index=False, float_format="%.6g")
    if not args.real:
        plot(runs, OUT / f"{stem}.png")


if __name__ == "__main__":
    main()
