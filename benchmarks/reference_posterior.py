"""The filter's posterior and evidence against two independent samplers on the same problem.

Problem: the measured PS E23 series (neck ratio and temperature) with the quasi-static pair,
calibrating fluidity and laser gain (the others fixed at their box centres), under the shipped
noise model of the case (sigma marginalised; AR(1) residuals for the reconstructed temperature).
The same prior (uniform on the box in the parameters' own coordinates) and likelihood are
* sampled by the filter (``sintercal.calibration.IterativeFilter``, to beta = 1),
* sampled with emcee (affine-invariant ensemble MCMC; long chains, split R-hat < 1.01),
* integrated with dynesty (nested sampling; evidence and weighted posterior samples).

Pass criteria: posterior means and 5/95 % quantiles of the filter within 3 Monte-Carlo standard
errors of emcee's (the filter's and emcee's errors combined), and the filter's log evidence within
0.3 of dynesty's. emcee and dynesty are benchmark-only dependencies (``pip install -e .[bench]``).

Writes ``benchmarks/out/reference_posterior.csv`` (one row per parameter and statistic) and
``reference_posterior.png``; prints the table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
CALIBRATED = ("fluidity", "laser_gain")


def build_problem():
    """(space, observations, batch model, log-likelihood of unit-cube points)."""
    import logging

    from sintercal.calibration.likelihood import compute_log_likelihood
    from sintercal.errors import InputError
    from sintercal.config import load_case, restrict_case
    from sintercal.io.absorption import absorption_table
    from sintercal.problem import BatchModel, observations_from_case, space_from_case

    logging.getLogger("sintercal.engine").setLevel(logging.ERROR)  # quasi-static by choice
    case = restrict_case(load_case(ROOT / "config" / "cases" / "ps_e23.yaml"), CALIBRATED,
                         fidelity="quasistatic")
    space, obs = space_from_case(case), observations_from_case(case)
    model = BatchModel(case, absorption_table(case))

    def log_like_unit(u):
        u = np.atleast_2d(u)
        inside = np.all((u > 0) & (u < 1), axis=1)
        out = np.full(len(u), -np.inf)
        if inside.any():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    out[inside] = compute_log_likelihood(obs, model(space.from_unit(u[inside])),
                                                         int(inside.sum()))
                except InputError:  # every simulation of the call failed: zero likelihood,
                    pass            # as the filter gives failed samples weight 0
        return out

    return space, obs, model, log_like_unit


def run_filter(space, obs, model, seed, posterior_ess):
    from sintercal.calibration import IterativeFilter

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = IterativeFilter(space, obs, {"n_samples": 80, "posterior_ess": posterior_ess}, seed=seed)
        recs = [r for r in f.run(model, 40) if r.analysed]
    return recs[-1], recs


def run_emcee(space, log_like_unit, seed, n_walkers=16, n_steps=15000, burn=3000):
    import emcee

    rng = np.random.default_rng(seed)
    p0 = rng.uniform(0.3, 0.7, size=(n_walkers, space.dim))
    sampler = emcee.EnsembleSampler(n_walkers, space.dim, log_like_unit, vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(p0, n_steps, progress=False)
    chain = sampler.get_chain(discard=burn)  # [steps, walkers, p]
    return chain, sampler


def split_rhat(chain):
    """Split R-hat per parameter of chains ``[steps, chains, p]`` (ArviZ's rank-normalised)."""
    import arviz as az

    draws = np.swapaxes(chain, 0, 1)  # [chains, draws, p]
    return np.array([float(az.rhat(az.convert_to_dataset({"x": draws[:, :, j]}))["x"])
                     for j in range(draws.shape[2])])


def mcmc_se(chain, stat):
    """Monte-Carlo standard error of ``stat`` of each parameter from an emcee chain
    (ArviZ's effective sample size of the chain)."""
    import arviz as az

    draws = np.swapaxes(chain, 0, 1)
    out = []
    for j in range(draws.shape[2]):
        ds = az.convert_to_dataset({"x": draws[:, :, j]})  # [chains, draws]
        res = (az.mcse(ds, method="mean") if stat == "mean"
               else az.mcse(ds, method="quantile", prob=stat))
        out.append(float(res["x"]))
    return np.array(out)


def run_dynesty(space, log_like_unit, seed, nlive=500):
    import dynesty

    sampler = dynesty.NestedSampler(lambda u: float(log_like_unit(u[None])[0]), lambda u: u,
                                    space.dim, nlive=nlive, rstate=np.random.default_rng(seed))
    sampler.run_nested(dlogz=0.05, print_progress=False)
    return sampler.results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--posterior-ess", type=float, default=2000.0,
                    help="the filter's posterior ESS floor (large, for a precise comparison)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    from sintercal.calibration import weighted_quantiles

    space, obs, model, log_like_unit = build_problem()
    times = {}
    t0 = time.perf_counter()
    last, recs = run_filter(space, obs, model, args.seed, args.posterior_ess)
    times["filter"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    chain, _ = run_emcee(space, log_like_unit, args.seed)
    times["emcee"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    dres = run_dynesty(space, log_like_unit, args.seed)
    times["dynesty"] = time.perf_counter() - t0

    rhat = split_rhat(chain)
    flat = space.from_unit(chain.reshape(-1, space.dim))
    chain_phys = space.from_unit(chain.reshape(-1, space.dim)).reshape(chain.shape)
    post = last.posterior
    dyn_w = np.exp(dres.logwt - dres.logz[-1])
    dyn_theta = space.from_unit(dres.samples)
    rows = []
    for j, name in enumerate(space.names):
        for stat, ours, ours_se, q in (("mean", post.mean, post.mean_se, None),
                                       ("q05", post.q05, post.q05_se, 0.05),
                                       ("q95", post.q95, post.q95_se, 0.95)):
            ref = flat[:, j].mean() if q is None else np.quantile(flat[:, j], q)
            ref_se = mcmc_se(chain_phys[:, :, j:j + 1], "mean" if q is None else q)[0]
            dyn = (dyn_w @ dyn_theta[:, j] / dyn_w.sum() if q is None
                   else weighted_quantiles(dyn_theta[:, j], dyn_w, [q])[0])
            se = float(np.hypot(ours_se[j], ref_se))
            rows.append({"parameter": name, "statistic": stat, "filter": float(ours[j]),
                         "filter_se": float(ours_se[j]), "emcee": float(ref), "emcee_se": ref_se,
                         "dynesty": float(dyn), "z": (float(ours[j]) - ref) / se,
                         "pass": bool(abs(float(ours[j]) - ref) <= 3 * se),
                         "emcee_rhat": float(rhat[j])})
    ev = {"parameter": "log_evidence", "statistic": "log_Z", "filter": float(last.log_evidence),
          "filter_se": float(last.log_evidence_se), "emcee": np.nan, "emcee_se": np.nan,
          "dynesty": float(dres.logz[-1]), "z": np.nan,
          "pass": bool(abs(last.log_evidence - dres.logz[-1]) <= 0.3), "emcee_rhat": np.nan}
    table = pd.DataFrame(rows + [ev])
    table.to_csv(args.out / "reference_posterior.csv", index=False, float_format="%.8g")
    print(table.to_string(index=False))
    print(f"dynesty log Z = {dres.logz[-1]:.3f} ± {dres.logzerr[-1]:.3f}; filter "
          f"{last.log_evidence:.3f} ± {last.log_evidence_se:.3f} after {len(recs)} iterations "
          f"({sum(r.n_samples for r in recs)} simulations, pooled ESS {last.ess_pooled:.0f}); "
          f"emcee {chain.shape[0] * chain.shape[1]} kept draws, R-hat max {rhat.max():.4f}")
    print("wall [s]: " + ", ".join(f"{k} {v:.0f}" for k, v in times.items()))
    _plot(space, recs, flat, dyn_theta, dyn_w, args.out / "reference_posterior.png")
    ok = bool(table["pass"].all()) and bool(rhat.max() < 1.01)
    print("PASS" if ok else "FAIL")
    return table, ok


def _plot(space, recs, flat, dyn_theta, dyn_w, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = np.concatenate([r.samples for r in recs])
    w = recs[-1].weights
    fig, axes = plt.subplots(1, space.dim, figsize=(4 * space.dim, 3.2))
    for j, ax in enumerate(np.atleast_1d(axes)):
        log = space.scales[j] == "log"
        x_all = [np.log10(v) if log else v for v in (theta[:, j], flat[:, j], dyn_theta[:, j])]
        lo, hi = np.quantile(x_all[1], [0.0005, 0.9995])  # the posterior's range (emcee's draws)
        lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
        bins = np.linspace(lo, hi, 50)
        for x, wt, label in ((x_all[0], w, "filter (beta = 1)"), (x_all[1], None, "emcee"),
                             (x_all[2], dyn_w, "dynesty")):
            ax.hist(x, bins=bins, weights=wt, density=True, histtype="step", label=label)
        unit = space.units[j]
        ax.set_xlabel(f"log10 {space.names[j]} [{unit}]" if log else f"{space.names[j]} [{unit}]")
        ax.set_ylabel("posterior density")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle("PS E23 (quasi-static pair): the same posterior by three samplers")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(0 if main()[1] else 1)
