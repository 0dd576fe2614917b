"""How closely can the sinter law fit the four isothermal PA12 replicate pairs? Least squares, three ways.

The pooled case (``config/cases/pa12_isothermal_pooled.yaml``) gives each pair its own fluidity
(a population effect) and shares the separation distance delta_c and the adhesive pull f_s/k1.
Whether a pair's posterior-median misfit is the pooling's fault or the law's shows in the best fit
the law can reach at all, by least squares on each pair's own measured points:

* ``per_pair_fs_fixed``: C1 and delta_c free per pair, f_s/k1 fixed at the MercuryDPM driver's 0.0016;
* ``per_pair_fs_free``: C1, delta_c and f_s/k1 free per pair (the law's floor for each pair);
* ``joint_shared``: C1 per pair, delta_c and f_s/k1 shared (the pooled case's structure, tau -> inf).

Each fit starts from the best few of a scrambled Sobol' design over the case's box (log scale) and is
polished by ``scipy.optimize.least_squares`` in log parameters, its Jacobian by forward differences
evaluated as one batch of simulations.

With ``--posterior results/pa12_isothermal_pooled`` (a finished run of the pooled case), it also
scores the joint least-squares point and the posterior median under the case's own likelihood
(AR(1) residuals over the case's grid of correlation times, sigma marginalised): whether the
posterior stays off the least-squares floor because its likelihood prefers another point, or
because the sampler missed it.

Usage::

    python benchmarks/pa12_replicate_fits.py [--design 128] [--starts 3] [--posterior DIR]

Prints a table of the neck-ratio RMSE per pair and writes ``benchmarks/out/pa12_replicate_fits.csv``
and ``benchmarks/out/pa12_replicate_fits.png`` (the best curves against the data).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.stats import qmc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from charts import save_chart  # noqa: E402

OUT = ROOT / "benchmarks" / "out"
CASE = ROOT / "config" / "cases" / "pa12_isothermal_pooled.yaml"
DRIVER_ADHESION = 0.0016  # f_s/k1 of the MercuryDPM driver [-]
SHARED = ("fluidity", "separation_distance", "sinter_adhesion_ratio")


class PairFit:
    """Residuals [-] of one or more pairs' neck ratios for batches of log-parameter vectors.

    ``free`` names the case parameters varied (natural log of each, SI units); the others take
    ``base``. The pooled case's effects carry the per-pair fluidity (ln C1_i = ln C1 + u_i).
    """

    def __init__(self, case, free: list[str], base: dict):
        from sintercal import problem

        self.case = case
        self.names = [p.name for p in case.parameters]
        self.free = free
        self.base = base
        self.model = problem.BatchModel(case)
        self.observations = problem.observations_from_case(case)
        box = {p.name: (p.lower, p.upper, p.scale) for p in case.parameters}
        self.lower = np.array([self._to_x(n, box[n][0]) for n in free])
        self.upper = np.array([self._to_x(n, box[n][1]) for n in free])

    def _is_effect(self, name: str) -> bool:
        return name in self.case.population.effects.values()

    def _to_x(self, name: str, value: float) -> float:
        return value if self._is_effect(name) else float(np.log(value))

    def theta(self, X: np.ndarray) -> np.ndarray:
        """Case-parameter rows (SI) for log-parameter rows X[N, free]."""
        T = np.tile([self.base.get(n, 0.0) for n in self.names], (len(X), 1))
        for j, name in enumerate(self.free):
            T[:, self.names.index(name)] = X[:, j] if self._is_effect(name) else np.exp(X[:, j])
        return T

    def residuals(self, X: np.ndarray) -> dict:
        """Pair name -> neck-ratio residuals[N, points] (model minus measurement) for rows X."""
        from sintercal.calibration.likelihood import interpolate_curves

        sims = self.model(self.theta(np.atleast_2d(X)))
        out = {}
        for exp in self.observations:
            x = interpolate_curves(*sims[exp.name], exp.times)[:, 0, :]
            out[exp.name.removesuffix(".neck_ratio")] = x - exp.values[0][None]
        return out

    def stacked(self, X: np.ndarray) -> np.ndarray:
        return np.concatenate(list(self.residuals(X).values()), axis=1)

    def fit(self, design: int, starts: int, seed: int) -> np.ndarray:
        """Best log-parameter vector: a Sobol' design, then least squares from its best rows."""
        u = qmc.Sobol(len(self.free), scramble=True, seed=seed).random(design)
        X0 = self.lower + u * (self.upper - self.lower)
        sse = np.sum(self.stacked(X0) ** 2, axis=1)
        h = 1e-4 * np.maximum(1.0, self.upper - self.lower)

        def jac(x):
            rows = np.vstack([x] + [x + h[j] * np.eye(len(x))[j] for j in range(len(x))])
            R = self.stacked(rows)
            return ((R[1:] - R[0]) / h[:, None]).T

        best = None
        for i in np.argsort(sse)[:starts]:
            sol = least_squares(lambda x: self.stacked(x[None])[0], X0[i], jac=jac,
                                bounds=(self.lower, self.upper), x_scale="jac", max_nfev=200)
            if best is None or sol.cost < best.cost:
                best = sol
        return best.x


def _single_pair(case, name: str, fs_free: bool):
    """The pooled case reduced to one pair, its own C1 carried by that pair's effect (C1 = 1)."""
    exp = case.experiment(name)
    free = [case.population.effects[name], "separation_distance"]
    if fs_free:
        free.append("sinter_adhesion_ratio")
    return dataclasses.replace(case, experiments=(exp,)), free


def main(argv=None):
    from sintercal.config import load_case

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--design", type=int, default=128, help="Sobol' points per fit (a power of 2)")
    ap.add_argument("--starts", type=int, default=3, help="least-squares starts per fit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--posterior", type=Path, help="a finished run's results/<case> folder of the pooled case")
    args = ap.parse_args(argv)
    case = load_case(CASE)
    base = {"fluidity": 1.0, "separation_distance": 2e-7, "sinter_adhesion_ratio": DRIVER_ADHESION,
            case.population.spread_name: 0.1}
    pairs = [e.name for e in case.experiments]
    rows, curves = [], {}

    for setting, fs_free in (("per_pair_fs_fixed", False), ("per_pair_fs_free", True)):
        for name in pairs:
            one, free = _single_pair(case, name, fs_free)
            fit = PairFit(one, free, base)
            x = fit.fit(args.design, args.starts, args.seed)
            r = fit.residuals(x[None])[name][0]
            values = dict(zip(free, fit.theta(x[None])[0, [fit.names.index(n) for n in free]]))
            rows.append({"setting": setting, "pair": name, "rmse": float(np.sqrt(np.mean(r ** 2))),
                         "fluidity": float(np.exp(values[free[0]])),
                         "separation_distance_m": values["separation_distance"],
                         "sinter_adhesion_ratio": values.get("sinter_adhesion_ratio", DRIVER_ADHESION)})
            curves[(setting, name)] = r

    free = [case.population.effects[n] for n in pairs] + ["separation_distance", "sinter_adhesion_ratio"]
    fit = PairFit(case, free, base)
    x = fit.fit(args.design, args.starts, args.seed)
    res = fit.residuals(x[None])
    T = fit.theta(x[None])[0]
    for name in pairs:
        r = res[name][0]
        rows.append({"setting": "joint_shared", "pair": name, "rmse": float(np.sqrt(np.mean(r ** 2))),
                     "fluidity": float(np.exp(T[fit.names.index(case.population.effects[name])])),
                     "separation_distance_m": float(T[fit.names.index("separation_distance")]),
                     "sinter_adhesion_ratio": float(T[fit.names.index("sinter_adhesion_ratio")])})
        curves[("joint_shared", name)] = r

    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.rename(columns={"rmse": "neck_rmse", "fluidity": "fluidity_1/(Pa s)",
                          "sinter_adhesion_ratio": "sinter_adhesion_ratio_-"}).to_csv(
        OUT / "pa12_replicate_fits.csv", index=False, float_format="%.6g")
    print(table.pivot(index="setting", columns="pair", values="rmse").to_string(float_format=lambda v: f"{v:.4f}"))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    _chart(case, fit, curves, pairs)
    if args.posterior is not None:
        _score_against_posterior(case, fit.theta(x[None])[0], args.posterior)


def _score_against_posterior(case, least_squares, folder: Path):
    """Print log L under the case's likelihood and the per-pair RMSE of the posterior median and
    of the joint least-squares point (the spread at its posterior median: it does not enter L)."""
    from sintercal import problem
    from sintercal.calibration.likelihood import compute_log_likelihood, interpolate_curves

    summary = pd.read_csv(folder / "posterior_summary.csv").set_index("parameter")
    names = [p.name for p in case.parameters]
    median = np.array([summary.loc[n, "q50"] for n in names])
    # the least-squares point in the case's columns: C1 = 1 and the pairs' fluidity in their effects
    rows = np.vstack([median, least_squares])
    obs = problem.observations_from_case(case)
    sims = problem.BatchModel(case)(rows)
    ll = compute_log_likelihood(obs, sims, len(rows))
    print("\nunder the case's likelihood (log L, nats) and the per-pair neck RMSE:")
    # the component-wise posterior median of the parameters, simulated once (rmse.csv's rmse_q50
    # is the RMSE of the posterior-median curve instead, which differs by up to ~1e-3)
    for label, value, r in zip(("median parameters", "joint least squares"), ll, range(2)):
        rmse = [float(np.sqrt(np.mean((interpolate_curves(*sims[e.name], e.times)[r, 0] - e.values[0]) ** 2)))
                for e in obs]
        print(f"  {label:20s} log L {value:8.2f}   RMSE " + " ".join(f"{v:.4f}" for v in rmse))


def _chart(case, fit, curves, pairs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs), 3.4), sharey=True)
    for ax, exp in zip(axes, fit.observations):
        t, x = exp.times, exp.values[0]
        ax.plot(t, x, "k.", label="measured")
        for setting, style in (("per_pair_fs_fixed", ":"), ("per_pair_fs_free", "-"), ("joint_shared", "--")):
            ax.plot(t, x + curves[(setting, exp.name.removesuffix(".neck_ratio"))], style, label=setting.replace("_", " "))
        ax.set(title=exp.name, xlabel="time [s]")
    axes[0].set_ylabel("neck ratio a/R [-]")
    axes[0].legend(fontsize=7)
    save_chart(fig, OUT / "pa12_replicate_fits.png")


if __name__ == "__main__":
    main()
