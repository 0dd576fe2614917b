"""Coverage of the posterior's central intervals on twin experiments.

Each replicate draws a true parameter set from the prior (uniform on the case's box in its
coordinates), simulates the experiment with it, adds measurement noise of known size and
calibrates the synthetic data with the filter to beta = 1. Over the replicates, the truth must lie
inside the central 50 % and 90 % posterior intervals of every parameter at their nominal rates:
with truths drawn from the prior, a correct posterior covers exactly (simulation-based
calibration), whatever the model's non-linearity. Reported with the binomial 99 % band of the
nominal rate for the number of replicates.

Case: PS E23 with the quasi-static pair (cheap: ~1 ms per simulation), calibrating fluidity,
laser gain and convection; the other parameters fixed at their box centres.

Scenarios (``--scenario``):
* ``white``: independent Gaussian noise, analysed with independent residuals;
* ``ar1``: Ornstein-Uhlenbeck noise (correlation time 0.1 s, as a resampled curve has), analysed
  with the AR(1) residual model (the shipped default for resampled series);
* ``ar1-as-white``: the same correlated noise analysed as independent -- what the default avoids.

The noise level is estimated by the analysis (sigma marginalised, the default) or known
(``--noise fixed``).

Writes ``benchmarks/out/coverage.csv`` (``scenario, noise, parameter, nominal, coverage,
n_replicates, band_low, band_high, inside_band``) and ``coverage.png``; prints the table.

    python benchmarks/posterior_coverage.py            # 200 replicates x 3 scenarios
    python benchmarks/posterior_coverage.py --replicates 20 --scenario white   # a quick look

(Not named ``coverage.py``: a script of that name in this folder would shadow the ``coverage``
package that numba imports, for every benchmark run as a script.)
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import sys
import time
import warnings
from multiprocessing import get_context
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402
OUT = ROOT / "benchmarks" / "out"
CALIBRATED = ("fluidity", "laser_gain", "convection")
NOISE = {"neck_ratio": 0.005, "temperature_K": 1.0}  # a/R [-], K
TAU_S = 0.1
SCENARIOS = {"white": ("none", "none"), "ar1": ("ar1", "ar1"), "ar1-as-white": ("ar1", "none")}
NOMINAL = (0.5, 0.9)


def build_problem():
    """The cheap case: its space, observations (measured times) and batch model."""
    from sintercal.config import load_case, restrict_case
    from sintercal.io.absorption import absorption_table
    from sintercal.problem import BatchModel, observations_from_case, space_from_case

    case = restrict_case(load_case(ROOT / "config" / "cases" / "ps_e23.yaml"), CALIBRATED,
                         fidelity="quasistatic")
    model = BatchModel(case, absorption_table(case))
    return case, space_from_case(case), observations_from_case(case), model


def synthetic(observations, model, theta, rng, correlation):
    """Simulated series at ``theta`` plus noise (independent or AR(1)), and the exact curves."""
    from sintercal.calibration import interpolate_curves

    sims = model(theta[None])
    out = []
    for exp in observations:
        exact = interpolate_curves(*sims[exp.name], exp.times)[0, 0]
        sigma = NOISE[exp.observables[0]]
        if correlation == "ar1":
            e = np.empty(exp.n_times)
            e[0] = rng.normal()
            phi = np.exp(-np.diff(exp.times) / TAU_S)
            for i in range(1, exp.n_times):
                e[i] = phi[i - 1] * e[i - 1] + np.sqrt(1 - phi[i - 1] ** 2) * rng.normal()
        else:
            e = rng.normal(size=exp.n_times)
        out.append((exp, exact + sigma * e))
    return out


def replicate(args):
    """One twin experiment: ``{parameter: (truth, q05, q25, q75, q95)}`` and its diagnostics."""
    index, scenario, noise_kind, n_samples, max_iterations = args
    from sintercal.calibration import IterativeFilter, NoiseModel, Observations, weighted_quantiles

    warnings.simplefilter("ignore")
    import logging

    logging.getLogger("sintercal.calibration").setLevel(logging.ERROR)  # pile-up notes per replicate
    case, space, observations, model = _PROBLEM
    data_corr, model_corr = SCENARIOS[scenario]
    rng = np.random.default_rng(np.random.SeedSequence(2024, spawn_key=(index,)))
    while True:  # a truth the model cannot simulate is drawn again: the filter gives such samples
        truth = space.from_unit(rng.random((1, space.dim)))[0]  # weight 0, so its prior is the same
        data = synthetic(observations, model, truth, rng, data_corr)
        if all(np.all(np.isfinite(v)) for _, v in data):
            break
    series = []
    for exp, values in data:
        sigma = NOISE[exp.observables[0]]
        extra = {"correlation": "ar1", "correlation_time_s": TAU_S} if model_corr == "ar1" else {}
        noise = (NoiseModel("fixed", sigma=sigma, **extra) if noise_kind == "fixed"
                 else NoiseModel("estimated", scale=sigma, shape=1.0, **extra))
        series.append(dataclasses.replace(exp, values=values[None], noise=noise))
    f = IterativeFilter(space, Observations(series),
                        {"n_samples": n_samples, "posterior_ess": 200}, seed=index)
    t0 = time.perf_counter()
    recs = [r for r in f.run(model, max_iterations) if r.analysed]
    last = recs[-1]
    theta = np.concatenate([r.samples for r in recs])
    out = {"replicate": index, "iterations": len(recs), "converged": bool(last.converged),
           "ess": float(last.ess_pooled), "wall_s": time.perf_counter() - t0}
    for j, name in enumerate(space.names):
        q = weighted_quantiles(theta[:, j], last.weights, [0.05, 0.25, 0.75, 0.95])
        out[name] = (float(truth[j]), *map(float, q))
    return out


def _init():
    import logging

    global _PROBLEM
    # forcing the quasi-static pair is the point here: the twin's data come from the same model
    logging.getLogger("sintercal.engine").setLevel(logging.ERROR)
    _PROBLEM = build_problem()


def binomial_band(nominal, n, level=0.99):
    lo, hi = stats.binom.interval(level, n, nominal)
    return lo / n, hi / n


def coverage_table(rows, scenario, noise_kind, names):
    out = []
    for nominal in NOMINAL:
        lo_q, hi_q = {0.5: (2, 3), 0.9: (1, 4)}[nominal]
        for name in names:
            inside = [r[name][lo_q] <= r[name][0] <= r[name][hi_q] for r in rows]
            band = binomial_band(nominal, len(rows))
            cov = float(np.mean(inside))
            out.append({"scenario": scenario, "noise": noise_kind, "parameter": name,
                        "nominal": nominal, "coverage": cov, "n_replicates": len(rows),
                        "band_low": band[0], "band_high": band[1],
                        "inside_band": bool(band[0] <= cov <= band[1])})
    return out


def plot(table, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(table.groupby(["scenario", "noise"], sort=False))
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 3.4), squeeze=False)
    for ax, ((scenario, noise), g) in zip(axes[0], groups):
        for k, nominal in enumerate(NOMINAL):
            gn = g[g["nominal"] == nominal]
            x = np.arange(len(gn)) + 0.25 * (2 * k - 1)
            ax.bar(x, gn["coverage"], width=0.45, label=f"{int(nominal * 100)} % interval")
            ax.errorbar(x, np.full(len(gn), nominal),
                        yerr=[nominal - gn["band_low"], gn["band_high"] - nominal],
                        fmt="k_", capsize=4, lw=1)
        ax.set_xticks(np.arange(len(gn)), gn["parameter"], fontsize=8)
        ax.set_ylim(0, 1)
        ax.set_ylabel("coverage of the truth [-]")
        ax.set_title(f"{scenario} (sigma {noise})", fontsize=9)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle("twin experiments: coverage vs nominal (bars) with the binomial 99 % band")
    save_chart(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--scenario", choices=list(SCENARIOS), action="append")
    ap.add_argument("--noise", choices=("estimated", "fixed"), default="estimated")
    ap.add_argument("--n-samples", type=int, default=80)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2,
                    help="forked worker processes (1: in this process, e.g. under pytest)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    scenarios = args.scenario or list(SCENARIOS)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, diag = [], []
    t0 = time.perf_counter()
    if args.workers > 1:  # forked workers: only safe before this process has started threads
        pool = get_context("fork").Pool(args.workers, initializer=_init)
        run = lambda jobs: pool.map(replicate, jobs, chunksize=1)  # noqa: E731
    else:
        _init()
        pool, run = None, lambda jobs: [replicate(j) for j in jobs]  # noqa: E731
    try:
        for scenario in scenarios:
            jobs = [(i, scenario, args.noise, args.n_samples, args.iterations)
                    for i in range(args.replicates)]
            reps = run(jobs)
            rows += coverage_table(reps, scenario, args.noise, CALIBRATED)
            diag.append({"scenario": scenario, "replicates": len(reps),
                         "converged": int(sum(r["converged"] for r in reps)),
                         "median_iterations": float(np.median([r["iterations"] for r in reps])),
                         "median_ess": float(np.median([r["ess"] for r in reps]))})
            print(f"{scenario}: {len(reps)} replicates, {diag[-1]['converged']} converged, "
                  f"median {diag[-1]['median_iterations']:.0f} iterations", file=sys.stderr)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "coverage.csv", index=False, float_format="%.6g")
    pd.DataFrame(diag).to_csv(args.out / "coverage_runs.csv", index=False)
    plot(table, args.out / "coverage.png")
    print(table.to_string(index=False))
    print(pd.DataFrame(diag).to_string(index=False))
    print(f"wall {time.perf_counter() - t0:.0f} s")
    return table


if __name__ == "__main__":
    main()
