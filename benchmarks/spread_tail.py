"""Where the pooled filter's weight on the spread's upper tail goes missing, against an exact posterior.

The problem is ``tests/data/calibration/hierarchical.py``'s ``problem_with_trend`` (six groups
about a line, the effects centred about the groups' own line; tau's exact posterior from a
one-dimensional marginal, the line integrated out in closed form). For each run it records:

* per bin of tau, the exact posterior mass, the filter's weight at its stop and the number of
  pooled samples there (``--seeds`` runs at the workflow-like settings, posterior ESS 600);
* the filter's tau quantiles against the exact ones;
* log Z's and tau's error after every beta = 1 iteration of longer runs (posterior ESS 4000),
  with the pooled ESS and the heaviest sample (its weight and tau): how the tail fills as
  iterations are added;
* tau's mean from 100 000 fresh draws of one beta = 1 proposal (are the densities right?);
* tau's error with wider or heavier defensive copies.

Writes ``benchmarks/out/spread_tail.csv`` (one row per run and measure) and
``spread_tail.png`` (exact and filter weight per tau bin); prints the tables.

    python benchmarks/spread_tail.py            # 3 seeds, about 20 s on 2 cores
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tests" / "data" / "calibration")]
import hierarchical  # noqa: E402
from charts import save_chart  # noqa: E402

from sintercal.calibration import IterativeFilter, weighted_quantiles  # noqa: E402

OUT = HERE / "out"
EDGES = (0.0, 0.5, 1.0, 1.5, 1.8, 2.0)
QUANTILES = (0.05, 0.5, 0.95)
BASE = {"n_samples": 300, "max_num_components": 2, "posterior_ess": 600}


def run(space, obs, model, settings, seed, iterations=200):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = IterativeFilter(space, obs, settings, seed=seed).run(model, iterations)
    return [r for r in recs if r.analysed]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args(argv)
    threadpool_limits(1)  # one BLAS thread: the filter's small matrices run faster alone
    space, obs, model, truth = hierarchical.problem_with_trend(centred=True)
    j = space.names.index("tau")
    tau, density = hierarchical.tau_marginal_with_trend()
    cdf = np.cumsum(density)
    exact_q = np.interp(QUANTILES, cdf, tau)
    bins = list(zip(EDGES, EDGES[1:]))
    rows = [dict(run="exact", seed=-1, measure=f"mass tau in [{a}, {b})",
                 value=float(density[(tau >= a) & (tau < b)].sum())) for a, b in bins]
    rows += [dict(run="exact", seed=-1, measure=f"q{round(100 * q):02d}", value=float(v))
             for q, v in zip(QUANTILES, exact_q)]
    rows.append(dict(run="exact", seed=-1, measure="mean", value=float(tau @ density)))

    from sintercal.calibration.likelihood import compute_log_likelihood
    from sintercal.calibration.proposal import draw_samples, log_proposal_density
    from sintercal.calibration.weights import normalize_log_weights

    for seed in range(args.seeds):
        recs = run(space, obs, model, BASE, seed)
        theta = np.concatenate([r.samples for r in recs])
        w, t = recs[-1].weights, theta[:, j]
        for a, b in bins:
            inside = (t >= a) & (t < b)
            rows.append(dict(run="posterior_ess 600", seed=seed, measure=f"mass tau in [{a}, {b})",
                             value=float(w[inside].sum()), samples=int(inside.sum())))
        rows += [dict(run="posterior_ess 600", seed=seed, measure=f"q{round(100 * q):02d}", value=float(v))
                 for q, v in zip(QUANTILES, weighted_quantiles(t, w, list(QUANTILES)))]
        rows.append(dict(run="posterior_ess 600", seed=seed, measure="mean", value=float(w @ t),
                         iterations=len(recs), log_z_error=recs[-1].log_evidence - truth["log_z"]))
        # one beta = 1 proposal, sampled afresh and weighted exactly
        draws = draw_samples(space, recs[-1].proposal, 100_000, np.random.default_rng(seed))
        log_w = (space.log_prior(draws) + compute_log_likelihood(obs_list(obs), model(draws), len(draws))
                 - log_proposal_density(space, recs[-1].proposal, draws))
        fresh = normalize_log_weights(log_w)
        rows.append(dict(run="fresh draws of one beta = 1 proposal", seed=seed, measure="mean",
                         value=float(fresh @ draws[:, j]), samples=len(draws)))
        for label, extra in (("defensive scale 16", {"defensive_scale": 16.0}),
                             ("defensive fraction 0.3", {"defensive_fraction": 0.3})):
            other = run(space, obs, model, {**BASE, **extra}, seed)
            th = np.concatenate([r.samples for r in other])
            rows.append(dict(run=label, seed=seed, measure="mean",
                             value=float(other[-1].weights @ th[:, j]), iterations=len(other),
                             log_z_error=other[-1].log_evidence - truth["log_z"]))
        if seed < 2:  # the tail filling as beta = 1 iterations are added
            longer = run(space, obs, model, {**BASE, "posterior_ess": 4000}, seed + 1, 300)
            for r in longer:
                if r.beta < 1.0:
                    continue
                th = np.concatenate([x.samples for x in longer[:r.iteration + 1]])
                top = int(np.argmax(r.weights))
                rows.append(dict(run="posterior_ess 4000", seed=seed + 1, measure="mean",
                                 value=float(r.weights @ th[:, j]), iterations=r.iteration + 1,
                                 log_z_error=r.log_evidence - truth["log_z"],
                                 ess_pooled=round(r.ess_pooled), top_weight=float(r.weights[top]),
                                 top_tau=float(th[top, j])))
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "spread_tail.csv", index=False)
    pd.set_option("display.width", 160)
    print(table.to_string(index=False))
    chart(table, OUT / "spread_tail.png")


def obs_list(obs):
    from sintercal.calibration import Observations
    return obs if isinstance(obs, Observations) else Observations(obs)


def chart(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mass = table[table["measure"].str.startswith("mass")]
    exact = mass[mass["run"] == "exact"]
    runs = mass[mass["run"] == "posterior_ess 600"]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    x = np.arange(len(exact))
    ax.bar(x - 0.2, exact["value"], width=0.4, label="exact posterior")
    ax.bar(x + 0.2, runs.groupby("measure", sort=False)["value"].mean().clip(lower=1e-6), width=0.4,
           label="filter at its stop (mean of seeds)")
    ax.set_xticks(x, [m.replace("mass tau in ", "") for m in exact["measure"]])
    ax.set_yscale("log")
    ax.set_xlabel("tau bin")
    ax.set_ylabel("posterior mass")
    ax.set_title("the spread's upper tail: exact mass and the filter's weight", fontsize=9)
    ax.legend(fontsize=8)
    save_chart(fig, path)


if __name__ == "__main__":
    main()
