"""Simulation-based calibration of the pooled filter: pairs that differ, a learned sigma, AR(1) noise.

Each replicate draws everything the analysis treats as unknown from the prior it assumes (Talts et
al. 2018): two shared parameters, the population spread tau, five per-pair effects u_i ~ N(0, tau^2),
the noise sigma (sigma^2 ~ InvGamma(shape, shape scale^2), one sigma shared by the five series) and
the correlation time of the noise (one of the grid's times, 0 = independent). It simulates five
pairs of different radius with a Frenkel-like neck law,

    a/R_i(t) = x0 + sqrt(c exp(u_i) t / R_i),      c log-uniform, x0 uniform,

adds AR(1) noise, and calibrates with the filter to beta = 1 under exactly that model (the
``population`` prior, a noise group, the grid of correlation times). With truths from the prior,
a correct posterior covers each quantity at its nominal rate: the share of replicates whose truth
lies inside the central 50 % and 90 % intervals must fall inside the binomial 99 % band, for the
shared parameters, for tau and for the effects.

Each replicate also predicts a sixth pair of its population, never calibrated (radius
:data:`NEW_RADIUS`, relative covariate :data:`NEW_X`), the way the pipeline predicts a hold-out:
its points should fall inside the 90 % band of a new measurement 90 % of the time, and its
``rmse_quantile`` (where its miss falls among the misses its band allows,
``sintercal.comparison.miss_calibration``) should be uniform over replicates.

Writes ``benchmarks/out/pooled_coverage.csv`` (one row per replicate and quantity: truth, rank,
inside_50, inside_90, and the replicate's iterations, median per-iteration ESS / N at beta = 1,
how well each proposal matched the posterior, and its new pair's ``new_pair_*`` columns),
``pooled_coverage_summary.csv``, ``pooled_coverage_new_pair.csv`` and ``pooled_coverage.png``;
prints the summaries.

    python benchmarks/pooled_coverage.py                  # 200 replicates, wide settings, 2 processes
    python benchmarks/pooled_coverage.py --settings light # the suite's settings, 200 replicates
    python benchmarks/pooled_coverage.py --settings workflow --centred   # centred effects
    python benchmarks/pooled_coverage.py --settings workflow --trend     # effects about a trend

``--trend``: the pairs' rates follow a trend in a covariate besides their effects, as in the PS
pooled case (a slope b times the laser energy's relative offset x_i = (E_i - E_ref)/E_ref at 19,
21, 23, 25 and 27 uJ): a/R_i = x0 + sqrt(c exp(b x_i + u_i) t / R_i), b uniform on
(-SLOPE_BOUND, SLOPE_BOUND), and the slope's coverage is reported beside the others'. A linear
pattern in the five effects can stand in for the slope, so the trend adds a second ridge.
``--centred --trend``: c and b are the pairs' own least-squares line and the effects the residuals
about it (summing to zero and orthogonal to x_i, the last two derived), which removes that ridge.
"""

from __future__ import annotations

import argparse
import sys
import os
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

RADII = (0.8, 0.9, 1.0, 1.1, 1.2)   # pair radii (dimensionless): the law, not the effect
TIMES = np.linspace(0.1, 2.0, 12)   # observation times [s]
C_BOX = (0.05, 0.5)                 # c, log-uniform
X0_BOX = (0.0, 0.1)                 # x0, uniform
TAU_MAX = 1.0                       # tau uniform on (0, 1)
NOISE = {"scale": 0.02, "shape": 3.0}
CORRELATION_GRID = (0.0, 0.3)       # s
NOMINAL = (0.5, 0.9)
#: --trend: the covariate of each pair (relative laser energy about the mean, as the PS pooled
#: case's) and the slope's box; b x spans +-0.52 at the bound, the size of the effects at tau ~ 0.5
COVARIATE = (np.array([19.0, 21.0, 23.0, 25.0, 27.0]) - 23.0) / 23.0
SLOPE_BOUND = 3.0
#: the new pair each replicate predicts (an unseen pair of the population, as a hold-out): its
#: radius and its relative covariate (22 uJ, inside the calibrated range)
NEW_RADIUS = 1.05
NEW_X = (22.0 - 23.0) / 23.0
#: equal-weight posterior draws of its prediction (the pipeline's hold-outs draw 400 too)
NEW_DRAWS = 400
#: filter settings: ``wide`` (default) samples the 8-parameter pooled posterior closely enough to
#: cover at the nominal rates; ``light`` (the suite's smoke run) under-covers at 90 % (0.79-0.83
#: over 200 replicates: the ridge between the shared rate and the effects is explored too thinly)
#: ``workflow``: config/config.yaml's filter (80 samples, 2 components, posterior ESS 200), what a
#: pooled case without a ``filter:`` block of its own runs with; ``components``: light with the
#: wide setting's 4 mixture components (which of the two wide changes matters);
#: ``workflow_ess600``: the workflow's with a posterior ESS of 600 (more iterations at beta = 1);
#: ``wide_ess4000``: wide with a posterior ESS of 4000, what the PS pooled case runs with
SETTINGS = {"wide": ({"n_samples": 400, "max_num_components": 4, "posterior_ess": 600}, 120),
            "wide_ess4000": ({"n_samples": 400, "max_num_components": 4, "posterior_ess": 4000}, 200),
            "light": ({"n_samples": 120, "max_num_components": 2, "posterior_ess": 300}, 80),
            "components": ({"n_samples": 120, "max_num_components": 4, "posterior_ess": 300}, 80),
            "workflow": ({"n_samples": 80, "max_num_components": 2, "posterior_ess": 200}, 80),
            "workflow_ess600": ({"n_samples": 80, "max_num_components": 2, "posterior_ess": 600}, 160)}


def space(centred: bool = False, trend: bool = False):
    """The analysis' space; ``centred``: c is the pairs' mean and the effects sum to zero (the
    last one derived, the population mean integrated out; with ``trend`` c and b the pairs' own
    line, the last two derived); ``trend``: a slope ``b`` last."""
    from sintercal.calibration import ParameterSpace
    from sintercal.centring import derived_bounds

    bound = 4.0 * TAU_MAX
    effects = [f"u_{i}" for i in range(len(RADII))]
    population = {"spread": "tau", "effects": effects, "bound": bound}
    reach = dict.fromkeys(effects, bound)
    if centred:  # about the pairs' own line with a trend: the last two derived
        x = COVARIATE if trend else None
        widened = derived_bounds(bound, len(effects), x)
        reach.update(zip(effects[-len(widened):], widened))
        population["derived"] = effects[-1]
        if trend:
            population.update(derived_trend=effects[-2], covariate=COVARIATE.tolist())
    return ParameterSpace([{"name": "c", "lower": C_BOX[0], "upper": C_BOX[1], "scale": "log"},
                           {"name": "x0", "lower": X0_BOX[0], "upper": X0_BOX[1]},
                           {"name": "tau", "lower": 0.0, "upper": TAU_MAX},
                           *({"name": e, "lower": -reach[e], "upper": reach[e]} for e in effects),
                           *([{"name": "b", "lower": -SLOPE_BOUND, "upper": SLOPE_BOUND}] if trend else [])],
                          population=population)


def curves(theta) -> dict:
    """The model ``theta[N, 8] -> {pair: (times, curves[N, 1, T])}`` (``theta[N, 9]``: with the
    trend's slope last)."""
    theta = np.atleast_2d(theta)
    slope = theta[:, -1:] if theta.shape[1] > 3 + len(RADII) else np.zeros((theta.shape[0], 1))
    out = {}
    for i, r in enumerate(RADII):
        log_rate = theta[:, 3 + i:4 + i] + slope * COVARIATE[i]
        x = theta[:, 1:2] + np.sqrt(theta[:, 0:1] * np.exp(log_rate) * TIMES[None] / r)
        out[f"pair{i}"] = (TIMES, x[:, None, :])
    return out


def draw_truth(rng, sp):
    """Shared parameters, tau, effects (and the slope), sigma and correlation time from the
    analysis' prior."""
    from sintercal.calibration.population import PopulationPrior

    c = np.exp(rng.uniform(*np.log(C_BOX)))
    x0 = rng.uniform(*X0_BOX)
    tau = rng.uniform(0.0, TAU_MAX)
    bound = sp.population.bound
    pop = sp.population
    if pop.centred and pop.covariate is not None:  # residuals about their own line, free ones in the box
        from sintercal.centring import residual_projection

        residual = residual_projection(len(RADII), COVARIATE)
        e = rng.standard_normal(len(RADII)) * tau
        u = residual @ e
        while np.any(np.abs(u[:-2]) >= bound):
            e = rng.standard_normal(len(RADII)) * tau
            u = residual @ e
    elif pop.centred:  # i.i.d. normal effects less their mean, free ones inside the box
        e = rng.standard_normal(len(RADII)) * tau
        u = e - e.mean()
        while np.any(np.abs(u[:-1]) >= bound):
            e = rng.standard_normal(len(RADII)) * tau
            u = e - e.mean()
    else:
        u = e = PopulationPrior("tau", sp.population.effects, bound).draw_new(np.full(len(RADII), tau), rng)
    a = NOISE["shape"]
    sigma = np.sqrt(a * NOISE["scale"] ** 2 / rng.gamma(a, 1.0))
    tc = CORRELATION_GRID[rng.integers(len(CORRELATION_GRID))]
    slope = [rng.uniform(-SLOPE_BOUND, SLOPE_BOUND)] if "b" in sp.names else []
    return np.r_[c, x0, tau, u, slope], sigma, tc, e


def new_pair_truth(rng, sp, truth, e) -> float:
    """The log-rate offset of a sixth pair of the same population at covariate :data:`NEW_X`,
    about the line (or mean) the analysis' c and b describe: its population draw e_new ~ N(0, tau^2)
    less the five pairs' own fit of their draws ``e`` at NEW_X (centred); e_new itself (free)."""
    tau = truth[2]
    e_new = tau * rng.standard_normal()
    while abs(e_new) >= sp.population.bound:
        e_new = tau * rng.standard_normal()
    pop = sp.population
    if pop.centred and pop.covariate is not None:
        design = np.c_[np.ones(len(RADII)), COVARIATE]
        line = np.linalg.lstsq(design, e, rcond=None)[0]
        return float(e_new - line[0] - line[1] * NEW_X)
    if pop.centred:
        return float(e_new - e.mean())
    return float(e_new)


def ar1_noise(rng, sigma, tc):
    if tc == 0.0:
        return sigma * rng.standard_normal(TIMES.size)
    phi = np.exp(-np.diff(TIMES) / tc)
    e = np.empty(TIMES.size)
    e[0] = rng.standard_normal()
    for k in range(1, TIMES.size):
        e[k] = phi[k - 1] * e[k - 1] + np.sqrt(1 - phi[k - 1] ** 2) * rng.standard_normal()
    return sigma * e


def replicate(seed: int, settings: str = "wide", centred: bool = False, trend: bool = False) -> list:
    """One SBC replicate: rows ``quantity, truth, rank, inside_50, inside_90`` (``settings``: a
    key of :data:`SETTINGS`; ``centred``: the analysis and the truths with centred effects;
    ``trend``: with a slope in the relative energy)."""
    from sintercal.calibration import Experiment, IterativeFilter, weighted_quantiles
    from sintercal.calibration.summary import pooled

    rng = np.random.default_rng([seed, 77])
    sp = space(centred, trend)
    truth, sigma, tc, e = draw_truth(rng, sp)
    clean = curves(truth[None])
    noise = {**NOISE, "correlation": "ar1", "correlation_time_s": list(CORRELATION_GRID), "group": "neck"}
    obs = [Experiment(name, TIMES, ("neck_ratio",), x[0, 0] + ar1_noise(rng, sigma, tc), noise=noise)
           for name, (_, x) in clean.items()]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        filter_settings, max_iterations = SETTINGS[settings]
        recs = IterativeFilter(sp, obs, filter_settings, seed=seed).run(curves, max_iterations)
    analysed = [r for r in recs if r.analysed]
    efficiency = float(np.median([iteration_efficiency(sp, r) for r in analysed if r.beta == 1.0] or [np.nan]))
    pool = pooled(analysed)
    w = np.where(np.isfinite(pool["weights"]), pool["weights"], 0.0)
    w = w / w.sum()
    new = new_pair_check(np.random.default_rng([seed, 78]), sp, truth, e, sigma, tc, obs, pool["theta"], w)
    rows = []
    for j, name in enumerate(sp.names):
        x = pool["theta"][:, j]
        q = weighted_quantiles(x, w, [0.05, 0.25, 0.75, 0.95])
        rows.append({"replicate": seed, "quantity": name, "truth": float(truth[j]),
                     "rank": float(np.sum(w[x < truth[j]])),
                     "inside_50": bool(q[1] <= truth[j] <= q[2]), "inside_90": bool(q[0] <= truth[j] <= q[3]),
                     "converged": bool(analysed[-1].converged), "sigma": float(sigma),
                     "correlation_time_s": float(tc), "iterations": len(analysed),
                     "iteration_ess_per_n": efficiency, **new})
    return rows


def new_pair_check(rng, sp, truth, e, sigma, tc, obs, theta, w) -> dict:
    """Predict a sixth pair of the replicate's population the way the pipeline predicts a hold-out
    (``sintercal.predictive``): 400 equal-weight draws, each with a new effect from the population
    (``PopulationPrior.draw_new``), the band of a new measurement with the sigma the five pairs'
    noise group learned at each draw, and the miss against the misses that band allows
    (``add_miss_calibration``). Returns the replicate's ``new_pair_*`` columns: the RMSE of the
    median, the band's RMS spread, their ratio, the share of points inside the 90 % band, the
    ``rmse_quantile`` (uniform over replicates for a calibrated prediction) and the ratio range
    the band calls typical."""
    from sintercal.calibration import Experiment, Observations
    from sintercal.calibration.summary import predictive_table, resample_equal_weights
    from sintercal.comparison import band_rms, inside_90, median_rmse
    from sintercal.predictive import add_measurement_band, add_miss_calibration, noise_sums

    slope = truth[-1] if "b" in sp.names else 0.0
    log_rate = slope * NEW_X + new_pair_truth(rng, sp, truth, e)
    clean = truth[1] + np.sqrt(truth[0] * np.exp(log_rate) * TIMES / NEW_RADIUS)
    noise = {**NOISE, "correlation": "ar1", "correlation_time_s": list(CORRELATION_GRID), "group": "neck"}
    new_exp = Experiment("new", TIMES, ("neck_ratio",), clean + ar1_noise(rng, sigma, tc), noise=noise)
    draws = resample_equal_weights(w, NEW_DRAWS, rng)
    th = theta[draws]
    u_new = sp.population.draw_new(th[:, sp.names.index("tau")], rng, NEW_X if "b" in sp.names else 0.0)
    rate = th[:, 0:1] * np.exp((th[:, -1:] * NEW_X if "b" in sp.names else 0.0) + u_new[:, None])
    sims = {"new": (TIMES, (th[:, 1:2] + np.sqrt(rate * TIMES[None] / NEW_RADIUS))[:, None, :])}
    learned = noise_sums(Observations(obs), curves(th))
    new_obs = Observations([new_exp])
    table = predictive_table(new_obs, {"weights": np.full(NEW_DRAWS, 1.0 / NEW_DRAWS), "best_index": 0,
                                       "curves": sims})
    measured = add_measurement_band(table, new_obs, sims, np.arange(NEW_DRAWS), rng, learned)
    add_miss_calibration(table, measured)
    rmse, spread = median_rmse(table, "neck_ratio"), band_rms(table, "neck_ratio")
    first = table[table["grid"] == "data"].iloc[0]
    return {"new_pair_rmse": rmse, "new_pair_band_rms": spread, "new_pair_ratio": rmse / spread,
            "new_pair_inside_90": inside_90(table, "neck_ratio", ("q05_measured", "q95_measured")),
            "new_pair_rmse_quantile": float(first["rmse_quantile"]),
            "new_pair_ratio_q05": float(first["rmse_ratio_q05"]),
            "new_pair_ratio_q95": float(first["rmse_ratio_q95"])}


def iteration_efficiency(space, record) -> float:
    """Kish ESS / N of one iteration's own samples under its own proposal at beta = 1 (prior x
    likelihood / proposal): how well that proposal matched the posterior, 1 at best."""
    lw = space.log_prior(record.samples) + record.log_likelihood - record.log_proposal
    lw = np.where(np.isfinite(lw), lw, -np.inf)
    w = np.exp(lw - lw.max())
    return float(w.sum() ** 2 / (w * w).sum() / len(w))


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """Coverage per quantity (effects pooled as ``u``) with the binomial 99 % band."""
    rows = rows.assign(group=np.where(rows["quantity"].str.startswith("u_"), "u (effects)", rows["quantity"]))
    out = []
    for group, g in rows.groupby("group", sort=False):
        n = len(g)
        for nominal, col in zip(NOMINAL, ("inside_50", "inside_90")):
            lo, hi = stats.binom.ppf([0.005, 0.995], n, nominal) / n
            cov = float(g[col].mean())
            out.append({"quantity": group, "nominal": nominal, "coverage": cov, "n": n,
                        "band_low": lo, "band_high": hi, "inside_band": bool(lo <= cov <= hi)})
    return pd.DataFrame(out)


def run(replicates: int, processes: int = 2, settings: str = "wide", centred: bool = False,
        trend: bool = False) -> pd.DataFrame:
    from functools import partial

    one = partial(replicate, settings=settings, centred=centred, trend=trend)
    if processes > 1:
        with get_context("spawn").Pool(processes) as pool:
            parts = pool.map(one, range(replicates))
    else:
        parts = [one(s) for s in range(replicates)]
    return pd.DataFrame([row for part in parts for row in part])


def new_pair_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """Over replicates, the prediction of each replicate's new pair: the share of its points inside
    the 90 % band of a new measurement (mean, and its 5-95 % over replicates), the
    Kolmogorov-Smirnov p-value of ``rmse_quantile`` against uniform, the share of replicates whose
    RMSE is within a factor 1.5 of the band's RMS spread (what one calibrated pair gives), and the
    median range of ratios the bands call typical."""
    per = rows.groupby("replicate").first()
    q = per["new_pair_rmse_quantile"].to_numpy()
    ratio = per["new_pair_ratio"].to_numpy()
    inside = per["new_pair_inside_90"].to_numpy()
    return pd.DataFrame([{
        "n": len(per), "inside_90_mean": inside.mean(), "inside_90_q05": np.quantile(inside, 0.05),
        "inside_90_q95": np.quantile(inside, 0.95), "rmse_quantile_mean": q.mean(),
        "rmse_quantile_ks_pvalue": stats.kstest(q, "uniform").pvalue,
        "ratio_within_1p5": float(np.mean((ratio >= 1 / 1.5) & (ratio <= 1.5))),
        "ratio_median": float(np.median(ratio)),
        "ratio_q05_median": per["new_pair_ratio_q05"].median(),
        "ratio_q95_median": per["new_pair_ratio_q95"].median()}])


def plot(rows: pd.DataFrame, summary: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    names = list(dict.fromkeys(summary["quantity"]))
    for k, nominal in enumerate(NOMINAL):
        s = summary[summary["nominal"] == nominal].set_index("quantity").loc[names]
        x = np.arange(len(names)) + (k - 0.5) * 0.35
        ax1.bar(x, s["coverage"], width=0.33, color=f"C{k}", label=f"{int(nominal * 100)} % interval")
        ax1.vlines(x, s["band_low"], s["band_high"], color="k", lw=2)
    ax1.set_xticks(np.arange(len(names)), names)
    ax1.set(ylim=(0, 1), ylabel="share of replicates covering the truth",
            title="coverage (bars) and the binomial 99 % band (lines)")
    ax1.legend(fontsize=8)
    for name in names:
        g = rows[rows["quantity"].str.startswith("u_")] if name.startswith("u") else rows[rows["quantity"] == name]
        ax2.hist(g["rank"], bins=10, range=(0, 1), histtype="step", density=True, label=name)
    per = rows.groupby("replicate").first()
    ax2.hist(per["new_pair_rmse_quantile"], bins=10, range=(0, 1), histtype="step", density=True, color="k",
             lw=2, label="new pair's miss (rmse_quantile)")
    ax2.axhline(1.0, color="k", ls=":")
    ax2.set(xlabel="posterior rank of the truth", ylabel="density", title="ranks (uniform if calibrated)")
    ax2.legend(fontsize=8)
    save_chart(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--settings", choices=list(SETTINGS), default="wide")
    ap.add_argument("--centred", action="store_true",
                    help="centred effects: c the pairs' mean, the effects summing to zero")
    ap.add_argument("--trend", action="store_true",
                    help="a slope in the relative laser energy besides the effects (the PS pooled case)")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    rows = run(args.replicates, args.processes, args.settings, args.centred, args.trend)
    stem = "pooled_coverage" + ("" if args.settings == "wide" else f"_{args.settings}") + (
        "_centred" if args.centred else "") + ("_trend" if args.trend else "")
    rows.to_csv(OUT / f"{stem}.csv", index=False, float_format="%.6g")
    summary = summarise(rows)
    summary.to_csv(OUT / f"{stem}_summary.csv", index=False, float_format="%.6g")
    print(f"{args.replicates} replicates, settings {args.settings} {SETTINGS[args.settings][0]}"
          f"{', centred effects' if args.centred else ''}{', with a trend' if args.trend else ''}, converged: "
          f"{rows.groupby('replicate')['converged'].first().mean():.0%}")
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    per = rows.groupby("replicate").first()
    tau = rows[rows["quantity"] == "tau"].set_index("replicate")["truth"]
    print(f"per-iteration ESS/N at beta = 1 (median over replicates): {per['iteration_ess_per_n'].median():.2f}"
          f" (tau < 0.3: {per.loc[tau < 0.3, 'iteration_ess_per_n'].median():.2f}, tau > 0.6: "
          f"{per.loc[tau > 0.6, 'iteration_ess_per_n'].median():.2f}); iterations: median "
          f"{per['iterations'].median():.0f}")
    bands = ((0.0, 0.3), (0.3, 0.6), (0.6, TAU_MAX + 1e-12))
    print("90 % coverage of all quantities by the true tau: " + ", ".join(
        f"{lo:.1f}-{min(hi, TAU_MAX):.1f}: {rows[rows['replicate'].isin(tau[(tau >= lo) & (tau < hi)].index)]['inside_90'].mean():.2f}"
        for lo, hi in bands))
    new = new_pair_summary(rows)
    new.to_csv(OUT / f"{stem}_new_pair.csv", index=False, float_format="%.6g")
    n = new.iloc[0]
    where = f" at x = {NEW_X:+.3f}" if args.trend else ""
    print(f"a new pair{where} predicted from each replicate's posterior: {n['inside_90_mean']:.3f} of "
          f"its points inside the 90 % band of a new measurement (5-95 % over replicates "
          f"{n['inside_90_q05']:.2f}-{n['inside_90_q95']:.2f}); rmse_quantile mean {n['rmse_quantile_mean']:.3f}, "
          f"KS p = {n['rmse_quantile_ks_pvalue']:.3f} against uniform; RMSE within 1.5x of the band's RMS in "
          f"{n['ratio_within_1p5']:.0%} of replicates (median ratio {n['ratio_median']:.2f}, a band's own "
          f"5-95 % range {n['ratio_q05_median']:.2f}-{n['ratio_q95_median']:.2f}, medians)")
    plot(rows, summary, OUT / f"{stem}.png")


if __name__ == "__main__":
    main()
