"""How well can the model fit each experiment at all? Best converged fit by random search in the box.

The fit targets are neck-ratio RMSE <= 0.02 on every PS energy and <= 7 K on the PA12 temperature;
a case that cannot reach its bound should show why, and say which model change would. This
script searches each case's calibration box (and, for PS E27, the same box with C1 widened tenfold)
with a scrambled Sobol' design, scores every sample on the experiment's own points, re-runs the best
ones at half the time step (a result counts only if a/R moves by < 1e-3 at the measured points) and
plots the best converged
curves against the data.

Usage::

    python benchmarks/fit_limits.py [--quick] [--cases ps_e27 pa12_e192]

Prints a table and writes ``benchmarks/out/fit_limits.csv`` and ``benchmarks/out/fit_limits.png``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.stats import qmc  # noqa: E402

from sintercal.config import Case, load_case  # noqa: E402
from sintercal.engine import build_scene, model_values, simulate  # noqa: E402
from sintercal.io.absorption import absorption_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
KELVIN = 273.15


def _box_samples(case: Case, n: int, seed: int) -> dict:
    """Scrambled Sobol' samples of the case's box (log scale where the case says so)."""
    pars = case.parameters
    u = qmc.Sobol(len(pars), scramble=True, seed=seed).random(n)
    out = {}
    for j, p in enumerate(pars):
        lo, hi = p.lower, p.upper
        out[p.name] = lo * (hi / lo) ** u[:, j] if p.scale == "log" else lo + u[:, j] * (hi - lo)
    return out


def _scores(case: Case, res) -> dict:
    """RMSE of the neck ratio [-] and of the mean pair temperature [K] on the experiment's own times."""
    data = case.experiments[0].data
    out = {}
    t_n, x_n = data["neck_ratio"]
    sim = np.array([np.interp(t_n, res.times_s, r) for r in res.neck_ratio])
    out["neck"] = np.sqrt(np.mean((sim - x_n) ** 2, axis=1))
    if "temperature" in data:
        t_t, T_t = data["temperature"]
        pair = res.temperature_K.mean(axis=1) - KELVIN
        sim = np.array([np.interp(t_t, res.times_s, r) for r in pair])
        out["temperature"] = np.sqrt(np.mean((sim - T_t) ** 2, axis=1))
    return out


def study(name: str, n: int, c1_factor: float = 1.0, seed: int = 0, top: int = 6) -> dict:
    """Search one case; returns the best converged samples and their curves."""
    case = load_case(ROOT / "config" / "cases" / f"{name}.yaml")
    if c1_factor != 1.0:
        case = dataclasses.replace(case, parameters=tuple(
            dataclasses.replace(p, upper=p.upper * c1_factor) if p.name == "fluidity" else p
            for p in case.parameters))
    scene = build_scene(case, absorption=absorption_table(case))
    samples = _box_samples(case, n, seed)
    t0 = time.perf_counter()
    res = simulate(scene, model_values(case, samples), fidelity="auto")
    wall = time.perf_counter() - t0
    scores = _scores(case, res)
    ok = res.status == 0
    # rank on the neck for PS, on neck + temperature (each over its bound) for PA12
    rank = scores["neck"] / 0.02 if name.startswith("ps") else scores["neck"] / 0.015 + scores["temperature"] / 7.0
    rank = np.where(ok, rank, np.inf)
    best = np.argsort(rank)[:top]
    pick = {k: v[best] for k, v in samples.items()}
    fine = simulate(scene, model_values(case, pick), fidelity="auto", dt=scene.dt / 2)
    # converged where the fit is measured: at the experiment's own neck times (past E27's last neck
    # point a fully coalesced pair rings after the plastic cap; that part is never compared with data)
    t_n = case.experiments[0].data["neck_ratio"][0]
    at = lambda r: np.array([np.interp(t_n, r.times_s, c) for c in r.neck_ratio])  # noqa: E731
    change = np.max(np.abs(at(fine) - np.array([np.interp(t_n, res.times_s, res.neck_ratio[i]) for i in best])),
                    axis=1)
    converged = change < 1e-3
    case_dense = case.with_changes({"integration.output.mode": "uniform", "integration.output.n_times": 400,
                                    "integration.output.rows": 120})
    dense = simulate(build_scene(case_dense, absorption=scene.absorption), model_values(case, pick), fidelity="auto")
    upper = {p.name: p.upper for p in case.parameters}
    at_top = {k: np.mean(pick[k] > 0.8 * upper[k]) for k in pick if k in ("fluidity", "surface_tension")}
    return dict(name=name, label=f"{name}" + (f" (C1 box x{c1_factor:g})" if c1_factor != 1 else ""),
                case=case, samples=pick, scores={k: v[best] for k, v in scores.items()}, change=change,
                converged=converged, dense=dense, n=n, wall=wall, failed=int((~ok).sum()),
                models=res.model, at_top=at_top)


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="256 samples per study instead of 1024")
    ap.add_argument("--cases", nargs="*", default=["ps_e27", "pa12_e192"])
    args = ap.parse_args(argv)
    n = 256 if args.quick else 1024
    studies = []
    for name in args.cases:
        studies.append(study(name, n))
        if name == "ps_e27":
            studies.append(study(name, n, c1_factor=10.0))
    rows = []
    print(f"{'study':32s} {'samples':>7s} {'failed':>6s} {'wall s':>7s} {'best neck RMSE':>14s} "
          f"{'best T RMSE K':>13s} {'converged':>9s}")
    for s in studies:
        conv = s["converged"]
        i = int(np.flatnonzero(conv)[0]) if conv.any() else 0
        t_rmse = s["scores"].get("temperature", np.full(len(conv), np.nan))
        print(f"{s['label']:32s} {s['n']:7d} {s['failed']:6d} {s['wall']:7.1f} {s['scores']['neck'][i]:14.4f} "
              f"{t_rmse[i]:13.2f} {str(bool(conv[i])):>9s}")
        for j in range(len(conv)):
            row = {"study": s["label"], "rank": j, "neck_rmse": s["scores"]["neck"][j],
                   "temperature_rmse_K": t_rmse[j], "dt_half_change_neck": s["change"][j],
                   "converged": bool(conv[j])}
            row.update({f"{p.name}_{p.unit}".replace(" ", ""): s["samples"][p.name][j]
                        for p in s["case"].parameters})
            rows.append(row)
    import pandas as pd

    OUT.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(OUT / "fit_limits.csv", index=False)
    _plot(studies)
    print(f"wrote {OUT / 'fit_limits.csv'} and {OUT / 'fit_limits.png'}")
    return studies


def _plot(studies: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sum(2 if "temperature" in s["case"].experiments[0].data else 1 for s in studies)
    fig, axes = plt.subplots(1, panels, figsize=(4.6 * panels, 3.8), squeeze=False)
    k = 0
    for s in studies:
        data = s["case"].experiments[0].data
        res = s["dense"]
        for obs in ("neck_ratio", "temperature"):
            if obs not in data:
                continue
            ax = axes[0, k]
            k += 1
            t, y = data[obs]
            ax.plot(t, y, "ko", ms=3, label="experiment")
            for j in range(min(3, len(s["converged"]))):
                curve = res.neck_ratio[j] if obs == "neck_ratio" else res.temperature_K[j].mean(axis=0) - KELVIN
                score = s["scores"]["neck" if obs == "neck_ratio" else "temperature"][j]
                style = "-" if s["converged"][j] else ":"
                ax.plot(res.times_s, curve, style, lw=1.2,
                        label=f"#{j + 1}: RMSE {score:.3g}{' K' if obs != 'neck_ratio' else ''}"
                              f"{'' if s['converged'][j] else ' (not converged)'}")
            ax.set_xlim(0, max(t) * 1.1)
            ax.set_xlabel("time [s]")
            ax.set_ylabel("a/R [-]" if obs == "neck_ratio" else "pair temperature [°C]")
            ax.set_title(s["label"], fontsize=9)
            ax.legend(fontsize=7)
    fig.suptitle("Best fits found by a Sobol' search of the calibration box (dotted: not converged in Δt)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / "fit_limits.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
