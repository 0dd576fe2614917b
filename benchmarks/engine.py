"""Engine speed: pair-steps per second per core (batch of 80) and wall time of the isothermal run.

Per row: the best wall time and the best process CPU time; ``steps_per_cpu_s`` (steps per CPU
second) is the per-core rate that holds on a loaded machine too.

Prints a table, writes ``benchmarks/out/engine.csv`` and ``benchmarks/out/engine.png``. Usage:
``python benchmarks/engine.py [--quick]`` (quick: one isothermal reference run, one repeat).
MercuryDPM anchors (same machine kind, -O3, one core): 1.3 M steps/s (isothermal),
0.74 M steps/s (laser pair), 8.5 s per 11 053 031-step isothermal run.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sintercal.config import load_case  # noqa: E402
from sintercal.engine import build_scene, simulate  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
MERCURY_STEPS_PER_S = {"isothermal": 1.3e6, "laser": 0.74e6}


def _timed(fn, repeats=3):
    """Best wall time [s] and best process CPU time [s] of ``repeats`` calls after a warm-up call.

    The CPU time counts only the time the process ran, so on a machine shared with other work it
    stays near the quiet-machine figure where the wall time does not.
    """
    fn()  # compile / warm
    best, best_cpu = np.inf, np.inf
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - start)
        best_cpu = min(best_cpu, time.process_time() - start_cpu)
    return best, best_cpu


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="engine speed benchmark")
    ap.add_argument("--quick", action="store_true", help="one isothermal reference run, one repeat")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    numba.set_num_threads(1)  # per-core figures
    iso = load_case(REPO / "config/cases/pa12_isothermal.yaml")
    scene = build_scene(iso)
    refs = pd.read_csv(REPO / "tests/data/mercurydpm_neckgrowth/extra_samples.csv")
    if args.quick:
        refs = refs.iloc[:1]
    for _, r in refs.iterrows():  # one run per branch: adhesive, visco-elastic, viscous, cap
        values = {"fluidity": r["fluidity_C1_per_Pa_s"], "separation_distance": r["separation_distance_delta_c_m"]}
        wall, cpu = _timed(lambda: simulate(scene, values, fidelity="dynamic"), repeats=1 if args.quick else 2)
        rows.append(dict(scene="isothermal", sample=f"ref {int(r['sample'])}", batch=1, threads=1,
                         steps=scene.n_steps, wall_s=wall, cpu_s=cpu))
    rng = np.random.default_rng(0)
    batch = {"fluidity": 10 ** rng.uniform(-3, 2, 80), "separation_distance": 10 ** rng.uniform(-9, -3, 80)}
    short = iso.with_changes({"scene.end_time_s": 2.0})
    sc = build_scene(short)
    wall, cpu = _timed(lambda: simulate(sc, batch, fidelity="dynamic"), repeats=1)
    rows.append(dict(scene="isothermal", sample="80 random (C1, delta_c), 2 s", batch=80, threads=1,
                     steps=sc.n_steps * 80, wall_s=wall, cpu_s=cpu))
    for name in ("pa12_e192", "ps_e23"):
        case = load_case(REPO / f"config/cases/{name}.yaml")
        lsc = build_scene(case, absorption=(0.0, 1.0, np.full(2, 0.47), np.full(2, 0.47)))
        values = {p.model: np.exp(rng.uniform(np.log(p.lower), np.log(p.upper), 80))
                  if p.scale == "log" else rng.uniform(p.lower, p.upper, 80) for p in case.parameters}
        for threads in (1, 2):
            numba.set_num_threads(threads)
            wall, cpu = _timed(lambda: simulate(lsc, values, fidelity="dynamic"), repeats=1 if args.quick else 2)
            rows.append(dict(scene=f"laser {name}", sample="80 from the box", batch=80, threads=threads,
                             steps=lsc.n_steps * 80, wall_s=wall, cpu_s=cpu))
        numba.set_num_threads(1)
    frame = pd.DataFrame(rows)
    frame["steps_per_s_per_core"] = frame["steps"] / frame["wall_s"] / frame["threads"]
    frame["steps_per_cpu_s"] = frame["steps"] / frame["cpu_s"]
    frame["vs_mercurydpm"] = [r.steps_per_cpu_s / MERCURY_STEPS_PER_S["isothermal" if r.scene == "isothermal"
                                                                            else "laser"] for r in frame.itertuples()]
    frame.to_csv(OUT / "engine.csv", index=False)
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(frame.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    _plot(frame)
    print(f"\nwritten {OUT / 'engine.csv'} and {OUT / 'engine.png'}")


def _plot(frame: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r.scene}\n{r.sample}, {r.threads} thr" for r in frame.itertuples()]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(frame) + 1.5))
    ax.barh(range(len(frame)), frame["steps_per_cpu_s"] / 1e6, color="C0")
    for i, r in enumerate(frame.itertuples()):
        ax.text(r.steps_per_cpu_s / 1e6, i, f" {r.vs_mercurydpm:.1f}x MercuryDPM", va="center", fontsize=7)
    for key, style in (("isothermal", ":"), ("laser", "--")):
        ax.axvline(MERCURY_STEPS_PER_S[key] / 1e6, color="0.4", ls=style, lw=0.8, label=f"MercuryDPM {key}")
    ax.set_yticks(range(len(frame)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("dynamic model: M pair-steps per CPU second (per core)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "engine.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
