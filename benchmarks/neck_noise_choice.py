"""Which noise model the shipped neck series support: independent residuals or correlated (AR(1)).

For each case of a finished run (default: the cases of ``config/config.yaml``), the neck series
alone are scored under two noise models with the run's own pooled samples and their simulated
curves (no new simulation):

* ``independent``: the neck series' shipped model when it is uncorrelated (sigma marginalised);
* ``ar1_grid``: the same sigma prior with AR(1) residuals, the correlation time averaged over the
  grid ``GRID_S`` (uniform prior; 0 = independent is a member, so the grid can only lose by the
  log of its size where the residuals are white);
* and the model the case ships (``shipped``), for reference.

Each is the necks-alone evidence ``log Z`` of :func:`sintercal.calibration.summary.subset_log_evidence`
(importance sampling under the run's pooled proposal; error: the larger of the delta method and
the spread between the iterations at beta = 1), with the lag-1 autocorrelation of the best
sample's innovations under the model and its +-2/sqrt(n) bound.

The calibration was run under the shipped model, so a model whose posterior lies outside the
run's samples is estimated with a large stated error: read a row's error before its value.

Writes ``benchmarks/out/neck_noise_choice.csv`` and prints the table.

    snakemake --cores 2                        # the run whose stores are scored
    python benchmarks/neck_noise_choice.py     # its cases
    python benchmarks/neck_noise_choice.py --cases ps_e23 pa12_isothermal_pooled
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import warnings
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
GRID_S = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)   # correlation times [s] of the AR(1) grid


def _store_records(case_name, space, obs, settings, seed):
    """The analysed iterations of the case's store whose filter metadata match this problem."""
    from sintercal.calibration.store import DirectoryStore, run_metadata

    want = run_metadata(space, obs, settings, seed)
    for path in sorted((ROOT / "results" / case_name / "store").glob("*/")):
        store = DirectoryStore(path)
        if not store.exists():
            continue
        meta = store.read_metadata()
        if all(str(meta.get(k)) == str(v) for k, v in want.items()):
            return [r for r in store.read() if r.analysed]
    raise SystemExit(f"{case_name}: no finished store in results/{case_name}/store matches the case "
                     "and config/config.yaml's filter settings; run the workflow first")


def _neck_series(obs, noise_of):
    """The neck series of ``obs``, each with the noise model ``noise_of(series)``."""
    from sintercal.calibration import Observations

    necks = [e for e in obs if e.observables == ("neck_ratio",)]
    return Observations([dataclasses.replace(e, noise=noise_of(e)) for e in necks])


def _ar1_grid(e, grid=GRID_S):
    from sintercal.calibration.noise import NoiseModel

    spec = e.noise.to_dict()
    spec.update(correlation="ar1", correlation_time_s=list(grid))
    return NoiseModel.from_dict(spec)


def _independent(e):
    from sintercal.calibration.noise import NoiseModel

    spec = e.noise.to_dict()
    spec.update(correlation="none", correlation_time_s=None, correlation_breaks_s=[])
    return NoiseModel.from_dict(spec)


def _best_lag1(necks, records):
    """Largest |lag-1 autocorrelation| of the best sample's innovations over the neck series, and
    the bound 2/sqrt(n) of that series (a grid model uses its likeliest correlation time)."""
    from sintercal.calibration.checks import lag1_autocorrelation
    from sintercal.calibration.likelihood import compute_log_likelihood, interpolate_curves
    from sintercal.calibration.pointwise import grid_member
    from sintercal.calibration.summary import pooled

    pool = pooled(records)
    ll = compute_log_likelihood(necks, pool["curves"], len(pool["theta"]))
    best = int(np.nanargmax(ll))
    worst = (0.0, 0.0)
    for e in necks:
        t, x = pool["curves"][e.name]
        r = interpolate_curves(t, x[best:best + 1, :1, :], e.times)[0, 0] - e.values[0]
        noise = e.noise
        if noise.correlation_grid:
            each = [grid_member(noise, tau) for tau in noise.correlation_grid]
            noise = max(each, key=lambda m: float(m.log_likelihood(r[None], e.times)[0]))
        rho = lag1_autocorrelation(noise.innovations(r, e.times))
        if abs(rho) > abs(worst[0]):
            worst = (rho, 2.0 / np.sqrt(len(e.times)))
    return worst


def score(case_name, config, grid=GRID_S) -> list[dict]:
    from sintercal.calibration.summary import subset_log_evidence
    from sintercal.config import load_case
    from sintercal.io.seeds import case_seed
    from sintercal.problem import observations_from_case, settings_from_config, space_from_case

    case = load_case(ROOT / config["case_dir"] / f"{case_name}.yaml")
    space, obs = space_from_case(case), observations_from_case(case)
    settings = settings_from_config(config["filter"], case)
    records = _store_records(case_name, space, obs, settings, case_seed(config["seed"], case_name))
    rows = []
    models = {"shipped": lambda e: e.noise, "independent": _independent, "ar1_grid": lambda e: _ar1_grid(e, grid)}
    for label, noise_of in models.items():
        necks = _neck_series(obs, noise_of)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log_z, err = subset_log_evidence(space, records, necks)
            rho, bound = _best_lag1(necks, records)
        rows.append({"case": case_name, "model": label, "series": len(necks), "log_z_neck": log_z,
                     "error": err, "worst_lag1": rho, "lag1_bound": bound,
                     "shipped_noise": json.dumps([e.noise.to_dict() for e in _neck_series(obs, lambda e: e.noise)][0])})
    base = {r["model"]: r["log_z_neck"] for r in rows}
    for r in rows:
        r["minus_independent"] = r["log_z_neck"] - base["independent"]
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    ap.add_argument("--cases", nargs="*", help="default: the config's cases")
    ap.add_argument("--grid", nargs="+", type=float, default=list(GRID_S),
                    help="correlation times of the AR(1) grid [s] (0: independent)")
    args = ap.parse_args(argv)
    config = yaml.safe_load(args.config.read_text())
    rows = [row for name in (args.cases or config["cases"]) for row in score(name, config, tuple(args.grid))]
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.drop(columns="shipped_noise").to_csv(OUT / "neck_noise_choice.csv", index=False,
                                               float_format="%.6g")
    print(table.drop(columns="shipped_noise").to_string(index=False, float_format=lambda v: f"{v:.3f}"))


if __name__ == "__main__":
    main()
