"""Gauss-Hermite marginalisation of a pair's effect against the exact integral: why the effects are
sampled.

For one pair of the pooled PA12 replicates (``config/cases/pa12_isothermal_pooled.yaml``) at
shared parameters near its posterior, the pair's likelihood L_i(u) (its neck series, sigma fixed
at ``--sigma``) is simulated on a dense grid of effects u and the marginal

    M(tau) = integral N(u; 0, tau^2) L_i(u) du

is computed by the trapezoid rule on that grid (the reference) and by a K-node Gauss-Hermite rule,
``sum_k w_k / sqrt(pi) L_i(sqrt(2) tau x_k)``, K = 5 ... 40, each node simulated. A rule is usable
when doubling K leaves log M unchanged to well below a nat.

Writes ``benchmarks/out/pooling_quadrature.csv`` and ``pooling_quadrature.png``; prints the table.

    python benchmarks/pooling_quadrature.py
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import os
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.special import logsumexp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402
OUT = ROOT / "benchmarks" / "out"
CASE = ROOT / "config" / "cases" / "pa12_isothermal_pooled.yaml"


def pair_log_likelihood(case, pair: str, shared: dict, effects, sigma: float) -> np.ndarray:
    """log L of one pair's neck series at each effect u (fixed sigma, independent residuals)."""
    from sintercal import problem
    from sintercal.calibration.likelihood import interpolate_curves

    one = dataclasses.replace(case, experiments=(case.experiment(pair),))
    names = [p.name for p in one.parameters]
    theta = np.zeros((len(effects), len(names)))
    for name, value in shared.items():
        theta[:, names.index(name)] = value
    theta[:, names.index(one.population.effects[pair])] = effects
    sims = problem.BatchModel(one)(theta)
    (exp,) = problem.observations_from_case(one)
    x = interpolate_curves(*sims[exp.name], exp.times)[:, 0, :]
    r = x - exp.values[0][None]
    n = r.shape[1]
    return -0.5 * np.sum(r * r, axis=1) / sigma ** 2 - n * np.log(sigma) - 0.5 * n * np.log(2 * np.pi)


def main(argv=None):
    from sintercal.config import load_case

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pair", default="pa12_r30p4")
    ap.add_argument("--fluidity", type=float, default=1.72, help="shared C1 [1/(Pa s)]")
    ap.add_argument("--separation", type=float, default=2.0e-7, help="shared delta_c [m]")
    ap.add_argument("--adhesion", type=float, default=0.0016,
                    help="shared f_s/k1 [-] (the MercuryDPM driver's, as in the documented run)")
    ap.add_argument("--sigma", type=float, default=0.035, help="noise sigma [-] (the fits' RMSE)")
    ap.add_argument("--taus", type=float, nargs="+", default=[0.05, 0.1, 0.3, 1.0])
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    case = load_case(CASE)
    shared = {"fluidity": args.fluidity, "separation_distance": args.separation,
              "sinter_adhesion_ratio": args.adhesion}
    grid = np.linspace(-4.0, 4.0, 1601)
    ll_grid = pair_log_likelihood(case, args.pair, shared, grid, args.sigma)
    peak = grid[np.argmax(ll_grid)]
    half = ll_grid.max() - 0.5
    inside = grid[ll_grid >= half]
    print(f"{args.pair}: L_i(u) peaks at u = {peak:.3f}; width (log L within 0.5 of its peak) "
          f"{inside.max() - inside.min():.3f}")
    rows = []
    for tau in args.taus:
        log_prior = -0.5 * (grid / tau) ** 2 - np.log(tau) - 0.5 * np.log(2 * np.pi)
        f = ll_grid + log_prior
        ref = float(logsumexp(f) + np.log(grid[1] - grid[0]))  # trapezoid on a dense grid (ends ~0)
        for k in (5, 10, 20, 40):
            x, w = np.polynomial.hermite.hermgauss(k)
            ll = pair_log_likelihood(case, args.pair, shared, np.sqrt(2.0) * tau * x, args.sigma)
            gh = float(logsumexp(ll, b=w / np.sqrt(np.pi)))
            rows.append({"tau": tau, "nodes": k, "log_marginal_exact": ref, "log_marginal_gh": gh,
                         "error_nats": gh - ref, "node_spacing": float(np.sqrt(2) * tau * np.min(np.diff(x))),
                         "likelihood_width": float(inside.max() - inside.min())})
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "pooling_quadrature.csv", index=False, float_format="%.6g")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for tau, g in table.groupby("tau"):
        ax.plot(g["nodes"], np.abs(g["error_nats"]) + 1e-6, "o-", label=f"tau = {tau:g}")
    ax.set(xscale="log", yscale="log", xlabel="Gauss-Hermite nodes K",
           ylabel="|log M_GH - log M_exact| [nats]",
           title=f"{args.pair}: effect marginal by a fixed rule")
    ax.axhline(0.1, color="k", ls=":", lw=0.8)
    ax.legend(fontsize=8)
    save_chart(fig, OUT / "pooling_quadrature.png")


if __name__ == "__main__":
    main()
