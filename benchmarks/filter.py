"""Per-iteration overhead of the iterative Bayesian filter (the model excluded).

Problem size of the paper's runs: N = 80 samples, p = 5 parameters, d = 2 observables (neck ratio,
temperature), T = 142 observation times, 2-component full-covariance mixture; single-threaded BLAS.
Each iteration is timed in its parts: analyse (misfit, sigma solve, pooled posterior), propose
(mixture fit, drawing N samples), and the HDF5 write of both records; wall time and, because the
development machine is shared, the process CPU time of the same spans (``*_cpu_ms``).

Usage::

    python benchmarks/filter.py [--runs 5] [--iterations 6]

Prints a table and writes ``benchmarks/out/filter.csv`` and ``benchmarks/out/filter.png``.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

import sintercal.calibration.filter as filt  # noqa: E402
from sintercal.calibration import (Experiment, FilterSettings, Parameter,  # noqa: E402
                                   ParameterSpace, analyse, propose, start, write_record)

OUT = Path(__file__).resolve().parent / "out"
N, P, D, T = 80, 5, 2, 142
TRUTH = np.array([0.02, 0.03, 1e-3, 400.0, 0.6])
SPACE = ParameterSpace([
    Parameter("C1", 1e-3, 1e-1, "1/(Pa*s)", "log"),
    Parameter("gamma", 0.01, 0.05, "N/m"),
    Parameter("k1", 1e-4, 3e-3, "N/m", "log"),
    Parameter("h", 100.0, 1000.0, "W/(m^2*K)"),
    Parameter("emissivity", 0.1, 1.0, ""),
])
SIM_T = np.linspace(0.0, 2.0, 400)
OBS_T = np.linspace(0.01, 1.99, T)


def curves(theta, t):
    """A cheap smooth stand-in for the DEM: neck ratio and temperature of a heated pair."""
    c1, g, k1, h, e = (theta[:, j, None] for j in range(P))
    rate = c1 * g / 0.0006 * 10 + k1 * 100
    neck = 0.6 * (1 - np.exp(-rate * t[None])) ** 0.5
    temp = 300 + 200 * np.exp(-(h / 400 + e) * t[None]) * (1 - np.exp(-5 * t[None]))
    return np.stack([neck, temp], axis=1)


def model(theta):
    return {"pair": (SIM_T, curves(theta, SIM_T))}


def one_run(seed, n_iter, store):
    y = curves(TRUTH[None], OBS_T)[0]
    y *= 1 + 0.01 * np.random.default_rng(100 + seed).standard_normal(y.shape)
    obs = filt.Observations(Experiment("pair", OBS_T, ("neck_ratio", "temperature_K"), y))
    # the paper's weighting (sigma set by the ESS target), which this overhead table measures; the
    # series carries two observables and no noise model, which the bayesian likelihood refuses
    settings = FilterSettings(n_samples=N, max_num_components=2, likelihood="grainlearning")
    rows, history = [], []
    rec = start(SPACE, settings, seed)
    fit_time = []
    original = filt.fit_proposal

    def timed_fit(*a, **k):
        t0 = time.perf_counter()
        out = original(*a, **k)
        fit_time.append(time.perf_counter() - t0)
        return out

    filt.fit_proposal = timed_fit
    try:
        for k in range(n_iter):
            rec.simulations = model(rec.samples)          # the model: not timed
            c0, t0 = time.process_time(), time.perf_counter()
            done = analyse(SPACE, obs, settings, rec, history=history)
            t1 = time.perf_counter()
            nxt = propose(SPACE, settings, done, history)
            c2, t2 = time.process_time(), time.perf_counter()
            write_record(store, done, SPACE)
            write_record(store, nxt, SPACE)
            c3, t3 = time.process_time(), time.perf_counter()
            rows.append(dict(seed=seed, iteration=k, analyse_ms=1e3 * (t1 - t0),
                             mixture_fit_ms=1e3 * fit_time[-1],
                             propose_ms=1e3 * (t2 - t1), store_ms=1e3 * (t3 - t2),
                             total_ms=1e3 * (t3 - t0), compute_ms=1e3 * (t2 - t0),
                             compute_cpu_ms=1e3 * (c2 - c0), total_cpu_ms=1e3 * (c3 - c0),
                             sigma=done.sigma, ess=done.ess,
                             components=nxt.proposal.n_components))
            history.append(done)
            rec = nxt
    finally:
        filt.fit_proposal = original
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=6)
    args = ap.parse_args()
    import pandas as pd
    rows = []
    with threadpool_limits(1), warnings.catch_warnings(), tempfile.TemporaryDirectory() as tmp:
        warnings.simplefilter("ignore", UserWarning)
        one_run(99, 2, Path(tmp) / "warmup.h5")  # imports and first-call costs
        for seed in range(args.runs):
            rows += one_run(seed, args.iterations, Path(tmp) / f"run{seed}.h5")
    df = pd.DataFrame(rows)
    OUT.mkdir(exist_ok=True)
    df.to_csv(OUT / "filter.csv", index=False, float_format="%.17g")
    cols = ["analyse_ms", "mixture_fit_ms", "propose_ms", "store_ms", "compute_ms", "total_ms",
            "compute_cpu_ms", "total_cpu_ms"]
    table = df.groupby("iteration")[cols].median()
    print(f"N={N} p={P} d={D} T={T}, single-threaded, median over {args.runs} runs (ms); "
          f"load average {os.getloadavg()[0]:.2f} (wall times grow with load, CPU times less)")
    print(table.round(2).to_string())
    print("\nall iterations (ms): median, max, and the slowest iteration's best run (the least "
          "load-disturbed estimate of the worst case)")
    best_of_runs = df.groupby("iteration")[cols].min().max()
    print(pd.DataFrame({"median": df[cols].median(), "max": df[cols].max(),
                        "worst_iteration_best_run": best_of_runs}).round(2).to_string())
    print(f"ESS range: {df.ess.min():.4f} .. {df.ess.max():.4f} (target 0.3)")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    med = df.groupby("iteration")[["analyse_ms", "propose_ms", "store_ms"]].median()
    bottom = np.zeros(len(med))
    for col in med:
        ax.bar(med.index, med[col], bottom=bottom, label=col.replace("_ms", ""))
        bottom += med[col].to_numpy()
    ax.axhline(50, color="k", ls="--", lw=1, label="goal 50 ms")
    ax.set_xlabel("iteration")
    ax.set_ylabel("overhead per iteration [ms]")
    ax.set_title(f"filter overhead, N={N}, p={P}, d={D}, T={T}, 1 thread")
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "filter.png", dpi=120)
    print(f"wrote {OUT / 'filter.csv'} and {OUT / 'filter.png'}")


if __name__ == "__main__":
    main()
