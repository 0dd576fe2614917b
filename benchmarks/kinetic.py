"""Kinetic pair model: cost per simulation against the paper model, and its accuracy against itself.

For the PA12 (E = 192 uJ, 1 ms pulse) and PS (E = 23 uJ, 0.8 s pulse) scenes, samples are drawn
uniformly (log-uniform on log scales) across each case's own calibration box: the paper model's
(``pa12_e192``/``ps_e23`` with ``law="paper"``) and the kinetic law's (``pa12_e192_kinetic``/
``ps_e23_kinetic``). Both run on the same scene (experiment, output times, ray-traced absorption table
of the material), one call per sample, warm kernels, measured side by side in one run:

* the paper model, dynamic (inertia, velocity Verlet) at the case's production Δt, and with
  ``fidelity="auto"`` (quasi-static where its criterion allows) for reference;
* the kinetic law at rtol = 1e-3 ... 1e-7 (the cases use 1e-5), against a refined run of itself
  (rtol = 1e-10): max over the curve of |Δ a/R| and |ΔT| (both particles).

Cost is process CPU time per simulation (numba threads pinned to one; the machine is shared, so
only the ratio of two models measured in the same run means anything). The speed ratio is the
median paper cost over the median kinetic cost at the cases' rtol.

Usage::

    python benchmarks/kinetic.py [--quick]

Besides the box samples, each scene has one kinetic probe where the neck grows far (``PROBES``), so that
the accuracy figures are not only those of necks that hardly move.

Prints a table and writes ``benchmarks/out/kinetic.csv`` (one row per sample and run) and
``benchmarks/out/kinetic.png``.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import logging  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sintercal.config import load_case  # noqa: E402
from sintercal.engine import build_scene, model_values, simulate  # noqa: E402
from sintercal.io.absorption import absorption_table  # noqa: E402
from sintercal.problem import space_from_case  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
SCENES = {"pa12": ("pa12_e192", "pa12_e192_kinetic"), "ps": ("ps_e23", "ps_e23_kinetic")}
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
# kinetic probes where the neck moves a lot (most of the PS box, centred on the published WLF values,
# does not sinter at all): the best shared PS parameter set of a direct search, and a PA12 fit
PROBES = {"ps": dict(viscosity=4.1e12, laser_gain=6.65, convection=1290.0, neck_lag_length=3.6e-5,
                     neck_heating=6.66e6),  # the joint PS kinetic posterior median
          "pa12": dict(viscosity=139.1, activation_energy=1.532e5, laser_gain=6.93, convection=298.0,
                       pulse_start=6.65e-4, neck_lag_length=1.82e-4)}
REF_RTOL = 1e-10
SPEEDUP_GOAL = 100.0


def box_samples(case, n, seed):
    """n samples of the case's box, uniform on each parameter's scale, as model-parameter values."""
    space = space_from_case(case)
    theta = space.from_unit(np.random.default_rng(seed).uniform(size=(n, space.dim)))
    return model_values(case, {name: theta[:, j] for j, name in enumerate(space.names)})


def pick(values, i):
    return {k: float(v[i]) for k, v in values.items()}


def timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    res = fn()
    return res, time.process_time() - c0, time.perf_counter() - w0


def run(n_samples, seed):
    rows = []
    for material, (paper_name, kinetic_name) in SCENES.items():
        paper_case = load_case(REPO / f"config/cases/{paper_name}.yaml")
        kin_case = load_case(REPO / f"config/cases/{kinetic_name}.yaml")
        kin_scene = build_scene(kin_case, absorption=absorption_table(kin_case))  # the material's traced table
        paper_scene = build_scene(paper_case, absorption=kin_scene.absorption)
        pv = box_samples(paper_case, n_samples + 1, seed)
        kv = box_samples(kin_case, n_samples + 1, seed)
        for name, value in PROBES[material].items():  # the last kinetic sample is the probe
            kv[name][-1] = value
        simulate(paper_scene, pick(pv, 0), law="paper", fidelity="dynamic")  # compile / load the kernels
        simulate(paper_scene, pick(pv, 0), law="paper", fidelity="auto")
        simulate(kin_scene, pick(kv, 0), law="kinetic")
        for i in range(n_samples + 1):
            for fidelity in ("dynamic", "auto"):
                res, cpu, wall = timed(lambda: simulate(paper_scene, pick(pv, i), law="paper", fidelity=fidelity))
                rows.append(dict(material=material, model=f"paper_{fidelity}", sample=i, setting=paper_scene.dt,
                                 cpu_s=cpu, wall_s=wall, steps=paper_scene.n_steps if fidelity == "dynamic"
                                 else int(res.qs_steps[0]), status=int(res.status[0]),
                                 max_dneck=np.nan, max_dT_K=np.nan))
            ref = simulate(kin_scene, pick(kv, i), law="kinetic", rtol=REF_RTOL)
            for rtol in RTOLS:
                res, cpu, wall = timed(lambda: simulate(kin_scene, pick(kv, i), law="kinetic", rtol=rtol))
                rows.append(dict(material=material, model="kinetic", sample=i, setting=rtol, cpu_s=cpu, wall_s=wall,
                                 steps=int(res.qs_steps[0]), status=int(res.status[0]),
                                 max_dneck=float(np.max(np.abs(res.neck_ratio - ref.neck_ratio))),
                                 max_dT_K=float(np.max(np.abs(res.temperature_K - ref.temperature_K)))))
        # the kinetic law in one batched call (how calibration runs it), per simulation
        res, cpu, wall = timed(lambda: simulate(kin_scene, kv, law="kinetic"))
        rows.append(dict(material=material, model="kinetic_batch", sample=-1, setting=float(
            kin_case.integration.quasistatic.rtol), cpu_s=cpu / (n_samples + 1), wall_s=wall / (n_samples + 1),
            steps=int(np.median(res.qs_steps)), status=int(np.max(res.status)), max_dneck=np.nan, max_dT_K=np.nan))
    return rows


def summarise(rows, case_rtol):
    import pandas as pd

    df = pd.DataFrame(rows)
    lines = []
    print(f"{'material':8s} {'model':16s} {'setting':>10s} {'cpu/sim [s]':>12s} {'steps':>8s} "
          f"{'max|da/R|':>10s} {'max|dT| K':>10s} {'failed':>6s}")
    for (mat, model, setting), g in df.groupby(["material", "model", "setting"], sort=False):
        print(f"{mat:8s} {model:16s} {setting:10.1e} {g.cpu_s.median():12.3e} {int(g.steps.median()):8d} "
              f"{g.max_dneck.max():10.2e} {g.max_dT_K.max():10.2e} {int((g.status != 0).sum()):6d}")
    for mat, g in df.groupby("material", sort=False):
        kin = g[(g.model == "kinetic") & (g.setting == case_rtol)].cpu_s.median()
        batch = g[g.model == "kinetic_batch"].cpu_s.median()
        print(f"{mat}: kinetic per simulation, one call per sample {kin:.2e} s, batched {batch:.2e} s")
        for base in ("paper_dynamic", "paper_auto"):
            ratio = g[g.model == base].cpu_s.median() / kin
            lines.append((mat, base, ratio))
            flag = "" if base != "paper_dynamic" else ("  (goal >= %g: %s)" % (SPEEDUP_GOAL,
                                                                                "met" if ratio >= SPEEDUP_GOAL
                                                                                else "NOT met"))
            print(f"{mat}: {base} / kinetic(rtol {case_rtol:g}) cost ratio = {ratio:.0f}x{flag}")
    return df, lines


def chart(df, case_rtol, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (mat, g) in zip(axes, df.groupby("material", sort=False)):
        kin = g[g.model == "kinetic"]
        med = kin.groupby("setting").agg(cpu=("cpu_s", "median"), err=("max_dneck", "max")).sort_index()
        ax.loglog(med.cpu, np.maximum(med.err, 1e-12), "o-", label="kinetic (rtol 1e-3 ... 1e-7)")
        for rtol, r in med.iterrows():
            ax.annotate(f"{rtol:g}", (r.cpu, max(r.err, 1e-12)), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for base, style in (("paper_dynamic", "r--"), ("paper_auto", "m:")):
            cost = g[g.model == base].cpu_s.median()
            ax.axvline(cost, color=style[0], ls=style[1:], label=f"{base.replace('_', ' ')} (median cost)")
        ax.set_xlabel("CPU time per simulation [s]")
        ax.set_ylabel("max |Δ a/R| vs rtol 1e-10 (worst sample)")
        ratio = g[g.model == "paper_dynamic"].cpu_s.median() / kin[kin.setting == case_rtol].cpu_s.median()
        ax.set_title(f"{mat}: paper dynamic / kinetic(rtol {case_rtol:g}) = {ratio:.0f}x")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 samples per scene instead of 8")
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    case_rtol = float(load_case(REPO / "config/cases/pa12_e192_kinetic.yaml").integration.quasistatic.rtol)
    rows = run(3 if args.quick else 8, args.seed)
    df, _ = summarise(rows, case_rtol)
    OUT.mkdir(parents=True, exist_ok=True)
    df.rename(columns={"setting": "dt_s_or_rtol", "cpu_s": "cpu_s_per_sim", "wall_s": "wall_s_per_sim",
                       "max_dT_K": "max_dT_K"}).to_csv(OUT / "kinetic.csv", index=False)
    chart(df, case_rtol, OUT / "kinetic.png")
    print(f"wrote {OUT / 'kinetic.csv'} and {OUT / 'kinetic.png'}")


if __name__ == "__main__":
    main()
