"""The pooled filter's evidence and posterior against nested sampling (dynesty) on real data.

Problem: two of the measured isothermal PA12 replicate pairs (R = 30.4 and 32.1 um,
``config/cases/pa12_isothermal_pooled.yaml``), the quasi-static pair engine, one shared fluidity
C1 with a per-pair effect u_i ~ N(0, tau^2) and the spread tau calibrated: four parameters
(C1, tau, u_1, u_2). The separation distance is fixed at 2.0e-7 m, the pooled case's posterior
median, and each pair's neck noise is the case's own (sigma marginalised).

The same hierarchical prior (C1 log-uniform, tau uniform, each u_i a truncated normal given tau)
and likelihood are

* calibrated by the filter (``sintercal.calibration.IterativeFilter``, to beta = 1) with
  ``--seeds`` independent seeds at the workflow's default settings, and
* integrated by dynesty (static nested sampling; its prior transform maps the unit cube through
  the population's truncated-normal quantile, ``population_quantiles``).

Pass criteria: every filter run's log Z within 3 combined Monte-Carlo errors of dynesty's; the
spread of the filter's estimates matches its stated errors (z-scores against dynesty, and
against the mean of the other seeds, with a standard deviation in [0.5, 2]); posterior means of
the four parameters within 3 combined standard errors.

Writes ``benchmarks/out/pooled_reference.csv`` (one row per filter run),
``pooled_reference_summary.csv`` and ``pooled_reference.png``; prints both tables.
dynesty is a benchmark-only dependency (``pip install -e .[bench]``).

    python benchmarks/pooled_reference.py              # 10 filter seeds, dynesty nlive 150
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402
OUT = ROOT / "benchmarks" / "out"
POOLED = ROOT / "config" / "cases" / "pa12_isothermal_pooled.yaml"
PAIRS = ("pa12_r30p4", "pa12_r32p1")
SEPARATION_M = 2.0e-7   # the pooled case's posterior median of delta_c [m] (f_s/k1 fixed at 0.0016)
#: f_s/k1 of the MercuryDPM driver, fixed here as in the documented reference runs (the pooled case
#: calibrates it since; this benchmark checks the sampler on a fixed problem, not the fit)
ADHESION_RATIO = 0.0016
FILTER = {"n_samples": 80, "ess_target": 0.3, "posterior_ess": 200, "max_num_components": 2}


def derived_case(folder: Path) -> Path:
    """A case file (in ``folder``) that extends the pooled case: two pairs, delta_c and f_s/k1 fixed."""
    import yaml

    base = yaml.safe_load(POOLED.read_text())
    experiments = [dict(e, neck_ratio=str((POOLED.parent / e["neck_ratio"]).resolve()))
                   for e in base["experiments"] if e["name"] in PAIRS]
    case = {"extends": str(POOLED), "name": "pa12_two_pairs_pooled",
            "material": str(POOLED.parents[1] / "materials" / f"{base['material']}.yaml"),
            "description": "two PA12 replicate pairs, pooled fluidity, separation distance fixed",
            "integration": {**base["integration"], "fidelity": "quasistatic"},
            "fixed": {**base["fixed"], "separation_distance": SEPARATION_M,
                      "sinter_adhesion_ratio": ADHESION_RATIO},
            "parameters": [p for p in base["parameters"] if p["name"] == "fluidity"],
            "experiments": experiments}
    path = folder / "pa12_two_pairs_pooled.yaml"
    path.write_text(yaml.safe_dump(case, sort_keys=False))
    return path


def build_problem(case_path: Path):
    """(space, observations, batch model, batched log-likelihood of physical points)."""
    from sintercal.calibration.likelihood import compute_log_likelihood
    from sintercal.config import load_case
    from sintercal.errors import InputError
    from sintercal.problem import BatchModel, observations_from_case, space_from_case

    logging.getLogger("sintercal.engine").setLevel(logging.ERROR)
    case = load_case(case_path)
    space, obs = space_from_case(case), observations_from_case(case)
    model = BatchModel(case)

    def log_like(theta):
        theta = np.atleast_2d(theta)
        out = np.full(len(theta), -np.inf)
        inside = space.inside(theta)
        if inside.any():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    out[inside] = compute_log_likelihood(obs, model(theta[inside]), int(inside.sum()))
                except InputError:  # every simulation of the call failed: zero likelihood
                    pass
        return out

    return space, obs, model, log_like


def run_filter(space, obs, model, seed):
    from sintercal.calibration import IterativeFilter

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = [r for r in IterativeFilter(space, obs, FILTER, seed=seed).run(model, 80) if r.analysed]
    last = recs[-1]
    return last, time.perf_counter() - t0


class _BatchPool:
    """A stand-in for dynesty's process pool whose ``map`` hands its points to the batched engine
    in one call: the initial live points, and the queue of uniform draws inside the bound (each
    queued proposal keeps drawing from the bound until one lies above the likelihood threshold,
    as dynesty's ``unif`` sampler does point by point)."""

    def __init__(self, log_like_unit, prior_transform, size):
        self.log_like_unit, self.prior_transform, self.size = log_like_unit, prior_transform, size

    def map(self, func, args):
        from dynesty.internal_samplers import UniformBoundSampler
        from dynesty.utils import LogLikelihood, LoglOutput

        args = list(args)
        if isinstance(func, LogLikelihood):
            return [LoglOutput(float(v), func.blob) for v in self.log_like_unit(np.array(args))]
        if func is UniformBoundSampler.sample:
            return self._uniform(args)
        return list(map(func, args))

    def _uniform(self, args):
        from dynesty.internal_samplers import SamplerReturn
        from dynesty.utils import get_random_generator

        rstates = [get_random_generator(a.rseed) for a in args]
        calls = [0] * len(args)
        done = [None] * len(args)
        while any(d is None for d in done):
            pending = [i for i, d in enumerate(done) if d is None]
            per = max(1, -(-self.size // len(pending)))  # candidates per pending proposal
            cand = []
            for i in pending:
                bound = args[i].kwargs["bound"]
                while sum(1 for c in cand if c[0] == i) < per:
                    u = bound.samples(1, rstate=rstates[i]).flatten()
                    if np.all((u > 0) & (u < 1)):
                        cand.append((i, u))
            v = np.array([self.prior_transform(u) for _, u in cand])
            logl = self.log_like_unit(v)
            for (i, u), vi, li in zip(cand, v, logl):
                if done[i] is not None:
                    continue
                calls[i] += 1
                if li > args[i].loglstar:
                    done[i] = SamplerReturn(u=u, v=vi, logl=float(li), ncalls=calls[i],
                                            evaluation_history=[], tuning_info=None,
                                            proposal_stats={"n_proposals": 0})
        return done


def prior_transform(space):
    """Unit cube -> unit coordinates of the space under the hierarchical prior."""
    from sintercal.calibration.space import population_quantiles

    def transform(v):
        return space.to_unit(population_quantiles(space, space.from_unit(np.asarray(v)[None])))[0]

    return transform


def run_dynesty(space, log_like, seed, nlive):
    import dynesty

    def log_like_unit(u):
        return log_like(space.from_unit(np.atleast_2d(u)))

    transform = prior_transform(space)
    pool = _BatchPool(log_like_unit, transform, min(64, nlive))
    t0 = time.perf_counter()
    sampler = dynesty.NestedSampler(lambda u: float(log_like_unit(u)[0]), transform, space.dim,
                                    nlive=nlive, bound="multi", sample="unif",
                                    rstate=np.random.default_rng(seed), pool=pool, queue_size=min(64, nlive))
    sampler.run_nested(dlogz=0.05, print_progress=False)
    return sampler.results, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="independent filter runs")
    ap.add_argument("--nlive", type=int, default=150, help="dynesty's live points")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        space, obs, model, log_like = build_problem(derived_case(Path(tmp)))
    print(f"problem: {space}")

    rows = []
    for seed in range(args.seeds):
        last, wall = run_filter(space, obs, model, seed)
        post = last.posterior
        row = {"seed": seed, "log_z": last.log_evidence, "stated_error": last.log_evidence_se,
               "iterations": last.iteration + 1, "converged": bool(last.converged), "wall_s": wall}
        for j, name in enumerate(space.names):
            row[f"mean_{name}"], row[f"mean_se_{name}"] = post.mean[j], post.mean_se[j]
        rows.append(row)
        print(f"filter seed {seed}: log Z {row['log_z']:.4f} ± {row['stated_error']:.4f}, "
              f"{row['iterations']} iterations, {wall:.0f} s", flush=True)
        pd.DataFrame(rows).to_csv(OUT / "pooled_reference.csv", index=False, float_format="%.6g")
    res, dyn_wall = run_dynesty(space, log_like, 0, args.nlive)
    w = np.exp(res.logwt - res.logz[-1])
    w /= w.sum()
    dyn_theta = space.from_unit(res.samples)
    dyn_mean = w @ dyn_theta
    dyn_sd = np.sqrt(w @ (dyn_theta - dyn_mean) ** 2)
    dyn_ess = 1.0 / np.sum(w ** 2)
    dyn_z, dyn_err = float(res.logz[-1]), float(res.logzerr[-1])
    print(f"dynesty: log Z {dyn_z:.4f} ± {dyn_err:.4f}, {int(np.sum(res.ncall))} calls, {dyn_wall:.0f} s")

    for row in rows:
        row.update(dynesty_log_z=dyn_z, dynesty_error=dyn_err,
                   z=(row["log_z"] - dyn_z) / np.hypot(row["stated_error"], dyn_err))
        for j, name in enumerate(space.names):
            se = np.hypot(row[f"mean_se_{name}"], dyn_sd[j] / np.sqrt(dyn_ess))
            row[f"z_mean_{name}"] = (row[f"mean_{name}"] - dyn_mean[j]) / se
    runs = pd.DataFrame(rows)
    from evidence_error import leave_one_out_z

    runs["z_among_seeds"] = leave_one_out_z(runs["log_z"], runs["stated_error"])
    runs.to_csv(OUT / "pooled_reference.csv", index=False, float_format="%.6g")

    zcols = [c for c in runs if c.startswith("z_mean_")]
    summary = pd.DataFrame([{
        "filter_runs": len(runs), "dynesty_log_z": dyn_z, "dynesty_error": dyn_err,
        "dynesty_calls": int(np.sum(res.ncall)), "dynesty_wall_s": dyn_wall,
        "filter_mean_log_z": runs["log_z"].mean(), "filter_sd_log_z": runs["log_z"].std(ddof=1),
        "filter_mean_stated_error": runs["stated_error"].mean(),
        "z_sd": runs["z"].std(ddof=1), "z_max_abs": runs["z"].abs().max(),
        "z_sd_among_seeds": runs["z_among_seeds"].std(ddof=1),
        "within_3_errors": int((runs["z"].abs() <= 3).sum()),
        "mean_z_max_abs": float(runs[zcols].abs().to_numpy().max()),
        "filter_mean_wall_s": runs["wall_s"].mean()}])
    summary.to_csv(OUT / "pooled_reference_summary.csv", index=False, float_format="%.6g")
    print(summary.T.to_string(header=False, float_format=lambda v: f"{v:.4g}"))
    print("dynesty posterior mean / sd:", dict(zip(space.names, np.c_[dyn_mean, dyn_sd].round(5).tolist())))
    _plot(runs, dyn_z, dyn_err, OUT / "pooled_reference.png")


def _plot(runs, dyn_z, dyn_err, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.errorbar(runs["seed"], runs["log_z"], yerr=runs["stated_error"], fmt="o", capsize=3,
                label="filter: log Z ± stated error")
    ax.axhspan(dyn_z - dyn_err, dyn_z + dyn_err, color="C1", alpha=0.3, label="dynesty ± its error")
    ax.axhline(dyn_z, color="C1")
    ax.set(xlabel="filter seed", ylabel="log Z",
           title="Two PA12 pairs, pooled fluidity: filter against nested sampling")
    ax.legend(fontsize=8)
    save_chart(fig, path)


if __name__ == "__main__":
    main()
