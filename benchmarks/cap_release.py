"""Does ``auto`` ever hold a rising plastic cap in its quasi-static part, and how far is it from the
dynamic model on a calibrated posterior?

The quasi-static kernel holds delta_p at the cap delta* and frees it when the cap has risen by
more than its tolerance since the last step (docs/engine.md, "Fidelity"), not by comparing the
law's rate with the cap's: where a heated pair cools at the cap, a slowly rising cap could be
followed where the law's rate lags it. Whether that matters is a question about the posteriors
the pipeline actually produces. For each finished case of a run (``results/<case>/samples.csv``
and its ``calibration.h5``, whose absorption table the engine used), this script draws posterior
samples by weight (seeded) and simulates each with ``fidelity="auto"`` and with the dynamic model
at a quarter of the case's time step, then reports per case and experiment

* how ``auto`` ran the draws (``quasistatic``, ``hybrid``: dynamic first, ``dynamic``);
* how many draws have output rows at the cap inside their quasi-static part, and in how many of
  those the cap rises there (the situation in question);
* the largest |Δ a/R| between the two runs at the measured neck times (what the likelihood reads)
  and over every output row of the run.

Usage::

    python benchmarks/cap_release.py [--results results] [--draws 60] [--seed 0] [CASE ...]

Prints the table (one row per case and experiment) and writes ``benchmarks/out/cap_release.csv``
(``--out`` for another folder). Cases of the spring laws only: the kinetic law runs quasi-static only and has no spring cap.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"


def _experiment_row(case, name: str, scene, values: dict) -> dict:
    from sintercal.engine import simulate
    from sintercal.engine.layout import REGIME_CAP

    draws = len(next(iter(values.values())))
    auto = simulate(scene, values, fidelity="auto")
    ref = simulate(scene, values, fidelity="dynamic", dt=scene.dt / 4)
    if not (np.all(auto.status == 0) and np.all(ref.status == 0)):
        raise SystemExit(f"{case.name}, {name}: a run failed (status {auto.status}, {ref.status})")
    times = scene.times_s
    neck = case.experiment(name).data.get("neck_ratio")
    at_data = np.zeros(times.size, bool)  # the output row nearest each measured time
    if neck is not None:
        at_data[np.abs(times[None, :] - np.asarray(neck[0], float)[:, None]).argmin(axis=1)] = True
    held = rising = 0
    for i in range(draws):
        start = auto.handover_s[i] if np.isfinite(auto.handover_s[i]) else 0.0
        qs_part = (times >= start) if auto.model[i] != "dynamic" else np.zeros(times.size, bool)
        capped = qs_part & (auto.regime[i] == REGIME_CAP)
        if capped.any():
            held += 1
            rising += bool(np.any(np.diff(auto.plastic_overlap_m[i, capped]) > 0))
    models = dict(zip(*np.unique(auto.model, return_counts=True)))
    diff = np.abs(auto.neck_ratio - ref.neck_ratio)
    return {"case": case.name, "experiment": name, "law": case.contact.law, "draws": draws,
            **{f"n_{m}": int(models.get(m, 0)) for m in ("quasistatic", "hybrid", "dynamic")},
            "n_qs_rows_at_cap": held, "n_qs_cap_rising": rising,
            "max_dneck_at_data": float(diff[:, at_data].max()) if at_data.any() else float("nan"),
            "max_dneck_all_rows": float(diff.max())}


def case_rows(folder: Path, draws: int, seed: int) -> list[dict]:
    """One row per experiment of the finished case in ``folder`` (``results/<case>``)."""
    from sintercal.calibration import column_name
    from sintercal.config import load_case
    from sintercal.engine import build_scene
    from sintercal.engine.scene import model_values
    from sintercal.io.absorption import read_table, uses_traced_absorption

    if not (folder / "samples.csv").is_file():
        raise SystemExit(f"{folder}: no samples.csv (run the pipeline for case {folder.name!r} first)")
    case = load_case(ROOT / "config" / "cases" / f"{folder.name}.yaml")
    if case.contact.law == "kinetic":
        raise SystemExit(f"{folder.name}: the kinetic law runs quasi-static only (no dynamic model to "
                         "compare with, no spring and its plastic cap)")
    absorption = (read_table(folder / "calibration.h5", group="absorption_fit")
                  if uses_traced_absorption(case) else None)
    samples = pd.read_csv(folder / "samples.csv")
    w = samples["weight"].to_numpy(float)
    pick = np.random.default_rng(seed).choice(w.size, size=draws, p=w / w.sum())
    columns = {p.name: samples[column_name(p.name, p.unit)].to_numpy(float)[pick] for p in case.parameters}
    rows = []
    for e in case.experiments:
        scene = build_scene(case, experiment=e.name, absorption=absorption)
        rows.append(_experiment_row(case, e.name, scene, model_values(case, dict(columns), experiment=e.name)))
    return rows


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cases", nargs="*", help="case names (default: every case of a spring law "
                                             "with a samples.csv under --results)")
    ap.add_argument("--results", type=Path, default=ROOT / "results")
    ap.add_argument("--draws", type=int, default=60, help="posterior draws per case")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=OUT, help="folder of cap_release.csv")
    args = ap.parse_args(argv)
    from sintercal.config import load_case

    names = args.cases or sorted(
        p.parent.name for p in args.results.glob("*/samples.csv")
        if (ROOT / "config/cases" / f"{p.parent.name}.yaml").is_file()
        and load_case(ROOT / "config/cases" / f"{p.parent.name}.yaml").contact.law != "kinetic")
    if not names:
        raise SystemExit(f"no finished case under {args.results} (run the pipeline first)")
    table = pd.DataFrame([row for n in names for row in case_rows(args.results / n, args.draws, args.seed)])
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "cap_release.csv", index=False)
    with pd.option_context("display.width", 160, "display.float_format", "{:.2e}".format):
        print(table.to_string(index=False))
    return table


if __name__ == "__main__":
    sys.exit(main() is None)
