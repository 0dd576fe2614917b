"""sintercal's filter side by side with GrainLearning 2.0.5 on GrainLearning's linear regression.

Problem (GrainLearning 2.0.5's own regression check; docs/calibration.md "Verification"):
y = 0.2 x + 5, x = 0..99, N = 20 samples per iteration, box [0.1, 0.1]-[1, 10], one full-covariance
component, ESS target 0.3, 10 iterations (the same budget for both: GrainLearning's sigma_tol is
set to 1e-12 so it does not stop early). Seeds 0..4 (GrainLearning: ``random_state``; its initial
Halton design is unscrambled, ours is scrambled with the seed).

GrainLearning runs in its own virtual environment (so it cannot disturb the project's packages)::

    python -m venv /tmp/glvenv && /tmp/glvenv/bin/pip install grainlearning==2.0.5
    python benchmarks/filter_vs_grainlearning.py [--gl-python /tmp/glvenv/bin/python]

Reports per run the relative error of the most probable parameters, the ESS and sigma per
iteration, and the wall time per iteration; writes ``benchmarks/out/filter_vs_grainlearning.csv``.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sintercal.calibration import (Experiment, FilterSettings, Observations,  # noqa: E402
                                   Parameter, ParameterSpace, analyse, propose, start)

OUT = Path(__file__).resolve().parent / "out"
N_ITER, N_SAMPLES, SEEDS = 10, 20, range(5)
TRUE = np.array([0.2, 5.0])

# Runs inside GrainLearning's venv; prints one JSON line per iteration after the marker.
GL_SCRIPT = r'''
import json, sys, time, numpy as np
from grainlearning import BayesianCalibration
seed, n_iter, n_samples = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
x = np.arange(100.0); y = 0.2 * x + 5.0
def run_sim(calib):
    calib.system.set_sim_data([np.array(p[0] * x + p[1], ndmin=2) for p in calib.system.param_data])
cal = BayesianCalibration.from_dict({
    "num_iter": n_iter, "callback": run_sim, "save_fig": -1,
    "system": {"param_min": [0.1, 0.1], "param_max": [1, 10], "param_names": ["a", "b"],
               "num_samples": n_samples, "obs_names": ["f"], "ctrl_name": "u",
               "obs_data": y, "ctrl_data": x, "sim_name": "linear", "sigma_tol": 1e-12},
    "inference": {"Bayes_filter": {"ess_target": 0.3},
                  "sampling": {"max_num_components": 1, "n_init": 1, "random_state": seed,
                               "slice_sampling": True},
                  "initial_sampling": "halton"}})
rows = []
for k in range(n_iter):
    t0 = time.perf_counter()
    stop = cal.run_one_iteration()
    # the proposal for the next iteration is drawn at the start of run_one_iteration (k > 0)
    dt = time.perf_counter() - t0
    ess = cal.inference.Bayes_filter.ess
    rows.append({"iteration": k, "wall_ms": 1e3 * dt, "sigma": float(cal.system.sigma_max),
                 "ess": float(np.atleast_1d(ess)[-1]),
                 "best": [float(v) for v in cal.get_most_prob_params()]})
    if stop:
        break
print("@@GL@@" + json.dumps(rows))
'''


def run_grainlearning(python, seed):
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([python, "-c", GL_SCRIPT, str(seed), str(N_ITER), str(N_SAMPLES)],
                         capture_output=True, text=True, env=env, check=True)
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("@@GL@@"))
    return json.loads(line[len("@@GL@@"):])


def run_ours(seed):
    x = np.arange(100.0)
    space = ParameterSpace([Parameter("a", 0.1, 1.0), Parameter("b", 0.1, 10.0)])
    obs = Observations(Experiment("linear", x, ("f",), 0.2 * x + 5.0))
    # GrainLearning's own weighting (sigma set by the ESS target): the comparison is of that loop
    settings = FilterSettings(n_samples=N_SAMPLES, max_num_components=1, ess_target=0.3,
                              likelihood="grainlearning")
    rows, history = [], []
    rec = start(space, settings, seed)
    for k in range(N_ITER):
        t0 = time.perf_counter()
        th = rec.samples
        rec.simulations = {"linear": (x, (th[:, :1] * x[None] + th[:, 1:])[:, None, :])}
        done = analyse(space, obs, settings, rec, history=history)
        rec = propose(space, settings, done, history)
        history.append(done)
        rows.append({"iteration": k, "wall_ms": 1e3 * (time.perf_counter() - t0),
                     "sigma": done.sigma, "ess": done.ess, "best": done.posterior.best.tolist()})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gl-python", default="/tmp/glvenv/bin/python")
    args = ap.parse_args()
    import pandas as pd
    have_gl = Path(args.gl_python).exists()
    if not have_gl:
        print(f"GrainLearning interpreter {args.gl_python} not found: running sintercal only")
    records = []
    for seed in SEEDS:
        impls = [("sintercal", lambda: run_ours(seed))]
        if have_gl:
            impls.append(("grainlearning", lambda: run_grainlearning(args.gl_python, seed)))
        for name, fn in impls:
            for r in fn():
                a, b = r.pop("best")
                records.append(dict(impl=name, seed=seed, **r, best_a=a, best_b=b,
                                    err_a=abs(a / TRUE[0] - 1), err_b=abs(b / TRUE[1] - 1)))
    df = pd.DataFrame(records)
    OUT.mkdir(exist_ok=True)
    df.to_csv(OUT / "filter_vs_grainlearning.csv", index=False, float_format="%.17g")
    pd.set_option("display.width", 140)
    last = df[df.iteration == df.groupby(["impl", "seed"]).iteration.transform("max")]
    print("most probable parameters after the last iteration (relative error):")
    print(last[["impl", "seed", "iteration", "best_a", "best_b", "err_a", "err_b", "sigma"]]
          .to_string(index=False))
    print("\nESS per iteration (target 0.3), one column per seed:")
    print(df.pivot_table(index=["impl", "iteration"], columns="seed", values="ess")
          .round(3).to_string())
    print("\nsummary over seeds and iterations:")
    late = df[df.iteration >= 3]
    summ = df.groupby("impl").agg(wall_ms_median=("wall_ms", "median"))
    summ["ess_min_it>=3"] = late.groupby("impl").ess.min()
    summ["ess_max_it>=3"] = late.groupby("impl").ess.max()
    summ["max_abs_ess_dev"] = (df.ess - 0.3).abs().groupby(df.impl).max()
    summ["err_a_median"] = last.groupby("impl").err_a.median()
    summ["err_b_median"] = last.groupby("impl").err_b.median()
    summ["err_max"] = last.groupby("impl")[["err_a", "err_b"]].max().max(axis=1)
    summ["final_sigma_median"] = last.groupby("impl").sigma.median()
    print(summ.to_string(float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
