"""Engine fidelity: error in a/R and T against cost, dynamic Δt sweep vs the quasi-static model.

For the PA12 (E = 192 uJ, 1 ms pulse) and PS (E = 23 uJ, 0.8 s pulse) laser cases, samples are drawn
across the calibration box (Latin hypercube; plus a low-C1 stratum where the quasi-static criterion
tends to hold; plus fixed probes) and each sample is simulated, one call per sample, with

* the dynamic model at Δt = t_c/N, N = 10, 20, 50, 100, 1000 (t_c the sample's own collision time;
  PA12: t_c/N does not resolve the 1 ms pulse, min(t_c/1000, t_L/250) for the finest), and at the
  case's production Δt (shared by a batch: t_c of the stiffest k1 of the box / 50, <= t_L/50);
* the quasi-static model (``fidelity="quasistatic"``) at rtol = 1e-3 ... 1e-7;
* ``fidelity="auto"`` (quasi-static where its criterion allows, else dynamic then quasi-static).

Reference: the finest run above, recorded at every output time of every other run, halved in Δt
until a/R moves by less than 1e-4 (or a step cap); the finest of those is the reference (samples
where it does not converge are reported apart). Per run: max over the curve of |Δ a/R| and of |ΔT|
(both particles) against the reference, and wall and CPU time of the call (numba single-threaded,
warm; the chart uses CPU time, the machine being shared). Quasi-static samples are split by their
validity number ``res.lag`` against ``max_lag``. See ``benchmarks/engine_fidelity.md``.

Usage::

    python benchmarks/engine_fidelity.py [--quick]

Prints a table and writes ``benchmarks/out/engine_fidelity.csv`` (one row per sample and run) and
``benchmarks/out/engine_fidelity.png``.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import logging  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sintercal.config import load_case  # noqa: E402
from sintercal.engine import build_scene, simulate  # noqa: E402
from sintercal.io.absorption import absorption_table  # noqa: E402
from sintercal.engine.scene import collision_time, damping_from_restitution, step_count  # noqa: E402
from sintercal.errors import InputError  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
CASES = ("ps_e23", "pa12_e192")
STEPS_PER_COLLISION = (10, 20, 50, 100)
REF_STEPS = 1000            # reference Δt = t_c / 1000 ...
REF_STEPS_PER_PULSE = 250   # ... and <= t_L / 250 (PA12's 1 ms pulse)
PULSE_STEPS = 50            # a pulse-resolving dynamic run has Δt <= t_L / 50 (the cases' rule)
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
NECK_GOAL, TEMP_GOAL, SPEEDUP_GOAL = 2e-3, 1.0, 100.0
REF_TOL = 1e-4             # the reference: halving its Δt moves a/R by less than this
CLOCK = "cpu_s"             # the chart's cost axis: process CPU time (the machine is shared; wall in the CSV)
# a fixed probe: a PS sample of the box (C1 near its top, soft k1) that snaps from a/R = 0.98 to the cap
# 1.25 at t = 2.3-2.45 s; there a/R converges only to first order in Δt (measured: halving t_c/8000 still
# moves it by 1e-3), so its reference stays unconverged: reported apart from the statistics
PROBES = {"ps_e23": [dict(fluidity=123.699, surface_tension=0.0554794, stiffness=6.21035e-05, convection=473.671,
                          emissivity=0.285058, laser_gain=0.887651)]}
FLOOR = 1e-9                # errors below this (identical curves) are plotted at this value


# ---------------------------------------------------------------------------------------------------
# set-up

def output_times(scene):
    """Dense enough to catch the temperature peaks: uniform over the run plus the pulse's edges."""
    end, t_l = scene.end_time_s, scene.pulse_duration_s
    parts = [np.linspace(0.0, end, 251), scene.times_s]
    if t_l < 0.01 * end:   # short pulse (PA12): the first 5 ms finely, the first 0.2 s moderately
        parts += [np.linspace(0.0, 5 * t_l, 101), np.linspace(0.0, min(0.2, end), 101)]
    else:                  # long pulse (PS): its switch-on and switch-off
        parts += [np.linspace(0.0, 0.1, 51), np.linspace(t_l, min(t_l + 0.1, end), 51)]
    return np.concatenate(parts)


def scene_at(scene, dt, times):
    """The scene run at step ``dt`` with output at the steps nearest to ``times``."""
    steps = np.unique(np.rint(np.asarray(times) / dt).astype(np.int64))
    n_steps = max(step_count(scene.end_time_s, dt), int(steps[-1]))
    return replace(scene, dt=float(dt), n_steps=n_steps, out_steps=steps)


def draw_samples(case, n_box, n_low, seed, with_probes=False):
    """Latin hypercube over the case's box; ``n_low`` more with C1 in its lowest decade; the probes."""
    from scipy.stats import qmc

    pars = case.parameters
    out = {p.model: [] for p in pars}
    stratum = []
    for n, low in ((n_box, False), (n_low, True)):
        if n == 0:
            continue
        u = qmc.LatinHypercube(d=len(pars), seed=seed + (1 if low else 0)).random(n)
        for j, p in enumerate(pars):
            lo, hi = float(p.lower), float(p.upper)
            if low and p.model == "fluidity":
                hi = 10.0 * lo
            v = np.exp(np.log(lo) + u[:, j] * np.log(hi / lo)) if p.scale == "log" else lo + u[:, j] * (hi - lo)
            out[p.model].append(v)
        stratum += ["low C1" if low else "box"] * n
    for probe in PROBES.get(case.name, []) if with_probes else []:
        for k in out:
            out[k].append(np.array([probe[k]]))
        stratum.append("probe")
    return {k: np.concatenate(v) for k, v in out.items()}, np.array(stratum)


def timed(fn, repeats):
    """(result, best wall [s], best CPU [s]) over ``repeats`` calls."""
    best_w = best_c = np.inf
    res = None
    for _ in range(max(1, repeats)):
        c0, w0 = time.process_time(), time.perf_counter()
        res = fn()
        w1, c1 = time.perf_counter(), time.process_time()
        best_w, best_c = min(best_w, w1 - w0), min(best_c, c1 - c0)
    return res, best_w, best_c


def curve_errors(res, ref, row=0):
    """max |Δ a/R| and max |ΔT| over the curve of ``res[row]`` against the (single-sample) reference,
    the reference taken at the result's own output times (it records a step within Δt_ref/2 of each)."""
    t, rt = res.times_s, ref.times_s
    if res.status[row] != 0:
        return np.nan, np.nan
    neck = np.interp(t, rt, ref.neck_ratio[0])
    e_neck = float(np.max(np.abs(res.neck_ratio[row] - neck)))
    e_temp = max(float(np.max(np.abs(res.temperature_K[row, p] - np.interp(t, rt, ref.temperature_K[0, p]))))
                 for p in (0, 1))
    return e_neck, e_temp


# ---------------------------------------------------------------------------------------------------
# one material

def run_case(name, args, rows, notes):
    case = load_case(REPO / "config" / "cases" / f"{name}.yaml")
    t0 = time.perf_counter()
    flat = (0.0, 1.0, np.full(2, 0.45), np.full(2, 0.45))
    absorption = absorption_table(case) if args.absorption == "raytrace" else flat
    scene = build_scene(case, absorption=absorption)
    notes.append(f"{name}: scene built in {time.perf_counter() - t0:.1f} s (absorption: {args.absorption}); "
                 f"case dt = {scene.dt:.3g} s, {scene.n_steps} steps, {len(output_times(scene))} output times")
    scene = scene_at(scene, scene.dt, output_times(scene))
    max_lag = float(scene.quasistatic["max_lag"])
    vals, stratum = draw_samples(case, args.box, args.low, args.seed, with_probes=args.probes)
    n = len(stratum)
    k1 = vals["stiffness"]
    t_c = collision_time(scene.mass, k1, damping_from_restitution(scene.mass, k1, scene.base["restitution"]))
    t_l = scene.pulse_duration_s
    one = [{k: v[i:i + 1] for k, v in vals.items()} for i in range(n)]
    rep_dyn, rep_qs = args.repeats_dynamic, args.repeats_qs
    qs_scene = {r: replace(scene, quasistatic={**scene.quasistatic, "rtol": r}) for r in RTOLS}
    default_rtol = min(RTOLS, key=lambda r: abs(np.log(r / scene.quasistatic["rtol"])))  # for the progress line

    # dynamic configurations: (label, family, N, dt per sample, resolves the pulse)
    dyn = []
    for steps in STEPS_PER_COLLISION:
        raw = t_c / steps
        resolved = bool(np.all(raw <= t_l / PULSE_STEPS * (1 + 1e-9)))
        dyn.append((f"dyn t_c/{steps}" + ("" if resolved else " (pulse unresolved)"), "dynamic", steps, raw,
                    resolved))
        capped = np.minimum(raw, t_l / PULSE_STEPS)
        if not resolved and not np.allclose(capped, scene.dt, rtol=1e-9, atol=0):
            dyn.append((f"dyn min(t_c/{steps}, t_L/{PULSE_STEPS})", "dynamic", steps, capped, True))
        elif not resolved:
            notes.append(f"{name}: min(t_c/{steps}, t_L/{PULSE_STEPS}) = {scene.dt:.3g} s for every sample: "
                         f"that is the 'dyn case dt' row")
    dyn.append(("dyn case dt", "case", np.nan, np.full(n, scene.dt), True))
    dt_fine = np.minimum(t_c / REF_STEPS, t_l / REF_STEPS_PER_PULSE)
    capped_ref = t_c / REF_STEPS > dt_fine * (1 + 1e-9)
    fine_label = f"dyn t_c/{REF_STEPS}" + (f" ∧ t_L/{REF_STEPS_PER_PULSE}" if capped_ref.any() else "")
    if capped_ref.any():
        notes.append(f"{name}: finest dt = t_L/{REF_STEPS_PER_PULSE} = {t_l / REF_STEPS_PER_PULSE:.3g} s "
                     f"(< t_c/{REF_STEPS}) for {int(capped_ref.sum())} of {n} samples")

    # warm-up: compile or load the numba caches of both kernels
    t0 = time.perf_counter()
    for fid in ("dynamic", "quasistatic", "auto"):
        simulate(scene, one[0], fidelity=fid)
    notes.append(f"{name}: warm-up (numba compile or cache load) {time.perf_counter() - t0:.1f} s")

    case_rows = []
    for i in range(n):
        base = dict(material=name, sample=i, stratum=stratum[i], t_c_s=t_c[i],
                    **{f"p_{k}": v[i] for k, v in vals.items()})
        runs = []  # (row dict, result)
        for label, family, steps, dts, resolved in dyn:
            dt = float(dts[i])
            row = dict(base, config=label, family=family, steps_per_collision=steps, rtol=np.nan, dt_s=dt,
                       pulse_resolved=resolved, refused="")
            try:
                res, w, c = timed(lambda: simulate(scene, one[i], fidelity="dynamic", dt=dt), rep_dyn)
            except InputError as exc:
                row.update(refused=str(exc), wall_s=np.nan, cpu_s=np.nan)
                runs.append((row, None))
                continue
            row.update(steps=res.n_steps, status=int(res.status[0]), model="dynamic", wall_s=w, cpu_s=c)
            runs.append((row, res))
        for rtol in RTOLS:
            res, w, c = timed(lambda: simulate(qs_scene[rtol], one[i], fidelity="quasistatic"), rep_qs)
            runs.append((dict(base, config=f"qs rtol={rtol:.0e}", family="quasistatic", rtol=rtol, dt_s=np.nan,
                              refused="", status=int(res.status[0]), model="quasistatic", lag=float(res.lag[0]),
                              valid=bool(res.lag[0] <= max_lag), qs_steps=int(res.qs_steps[0]), wall_s=w,
                              cpu_s=c), res))
        res, w, c = timed(lambda: simulate(scene, one[i], fidelity="auto"), rep_qs)
        runs.append((dict(base, config="auto", family="auto", rtol=scene.quasistatic["rtol"], dt_s=scene.dt,
                          refused="", status=int(res.status[0]), model=str(res.model[0]),
                          handover_s=float(res.handover_s[0]), lag=float(res.lag[0]),
                          qs_steps=int(res.qs_steps[0]), wall_s=w, cpu_s=c), res))

        # t_c/1000 (PA12: and <= t_L/250), recorded at every output time of the runs above; then halve
        # Δt until a/R moves by < REF_TOL (or the step cap): the finest run is the reference
        times = np.concatenate([scene.times_s] + [r.times_s for _, r in runs if r is not None])
        fine_scene = scene_at(scene, dt_fine[i], times)
        fine, w, c = timed(lambda: simulate(fine_scene, one[i], fidelity="dynamic"), rep_dyn)
        fine_row = dict(base, config=fine_label, family="dynamic", steps_per_collision=REF_STEPS, rtol=np.nan,
                        dt_s=dt_fine[i], pulse_resolved=True, refused="", steps=fine.n_steps,
                        status=int(fine.status[0]), model="dynamic", wall_s=w, cpu_s=c)
        runs.append((fine_row, fine))
        coarse, coarse_scene, halvings = fine, fine_scene, 0
        while True:
            ref_scene = replace(coarse_scene, dt=coarse_scene.dt / 2, n_steps=2 * coarse_scene.n_steps,
                                out_steps=2 * coarse_scene.out_steps)
            ref, rw, rc = timed(lambda: simulate(ref_scene, one[i], fidelity="dynamic"), 1)
            halvings += 1
            d_neck = float(np.max(np.abs(ref.neck_ratio[0] - coarse.neck_ratio[0])))
            d_temp = float(np.max(np.abs(ref.temperature_K[0] - coarse.temperature_K[0])))
            converged = d_neck < REF_TOL
            if converged or 2 * ref_scene.n_steps > args.max_ref_steps:
                break
            coarse, coarse_scene = ref, ref_scene
        rows.append(dict(base, config="reference", family="reference", steps_per_collision=np.nan, rtol=np.nan,
                         dt_s=ref_scene.dt, pulse_resolved=True, refused="", steps=ref.n_steps,
                         status=int(ref.status[0]), model="dynamic", wall_s=rw, cpu_s=rc, ref_halvings=halvings,
                         ref_converged=converged, err_neck=d_neck, err_temp_K=d_temp,
                         err_note="finest run vs the run at twice its dt"))

        t50 = case_row = None
        for row, res in runs:
            if res is not None:
                row["err_neck"], row["err_temp_K"] = curve_errors(res, ref)
            row["ref_converged"] = converged
            if row["config"] in ("dyn t_c/50", f"dyn min(t_c/50, t_L/{PULSE_STEPS})"):
                t50 = row
            if row["config"] == "dyn case dt":
                case_row = row
        t50 = t50 or case_row  # PA12: the pulse-resolving Δt = min(t_c/50, t_L/50) is the case Δt
        for row, _ in runs:
            # the costs this row is compared with: the sample's t_c/1000, t_c/50 and case-dt runs
            row.update(cost_tc1000_wall_s=fine_row["wall_s"], cost_tc1000_cpu_s=fine_row["cpu_s"],
                       cost_tc50_wall_s=t50["wall_s"], cost_tc50_cpu_s=t50["cpu_s"],
                       cost_case_wall_s=case_row["wall_s"], cost_case_cpu_s=case_row["cpu_s"])
            case_rows.append(row)
        qs6 = next(r for r, _ in runs if r["family"] == "quasistatic" and r["rtol"] == default_rtol)
        print(f"  {name} sample {i:2d} ({stratum[i]}): k1 = {k1[i]:.3g} N/m, C1 = {vals['fluidity'][i]:.3g}; "
              f"t_c/1000 {fine.n_steps} steps {fine_row['cpu_s']:.2f} s CPU; reference dt/{2 ** halvings} "
              f"({'converged' if converged else 'NOT converged'}: {d_neck:.1e}); QS rtol {qs6['rtol']:.0e} "
              f"lag {qs6['lag']:.2g} err {qs6['err_neck']:.1e}; auto {runs[-2][0]['model']}", flush=True)

    # batch timings (one call per group of samples: the production way to run them), per validity group
    groups = [("dyn case dt", scene, "dynamic", None)] + [(f"qs rtol={r:.0e}", qs_scene[r], "quasistatic", None)
                                                         for r in RTOLS] + [("auto", scene, "auto", None)]
    for label, sc, fid, _ in groups:
        mine = [r for r in case_rows if r["config"] == label]
        key = "valid" if fid == "quasistatic" else ("model" if fid == "auto" else None)
        parts = {}
        for r in mine:
            parts.setdefault(r[key] if key else "", []).append(r)
        for _, members in parts.items():
            idx = np.array([r["sample"] for r in members])
            sub = {k: v[idx] for k, v in vals.items()}
            _, w, c = timed(lambda: simulate(sc, sub, fidelity=fid), rep_qs if fid != "dynamic" else rep_dyn)
            for r in members:
                r.update(batch_wall_s=w / len(idx), batch_cpu_s=c / len(idx), batch_size=len(idx))
    for r in case_rows:
        for clock in ("wall", "cpu"):
            own = r.get(f"{clock}_s", np.nan)
            r[f"speedup_vs_ref_{clock}"] = r[f"cost_tc1000_{clock}_s"] / own
            r[f"speedup_vs_tc50_{clock}"] = r[f"cost_tc50_{clock}_s"] / own
            r[f"speedup_vs_case_{clock}"] = r[f"cost_case_{clock}_s"] / own
            r[f"batch_speedup_vs_ref_{clock}"] = r[f"cost_tc1000_{clock}_s"] / r.get(f"batch_{clock}_s", np.nan)
    rows.extend(case_rows)

    if args.coverage:  # how much of the box the criterion allows: QS only, many samples
        cov, _ = draw_samples(case, args.coverage, 0, args.seed + 7)
        res = simulate(scene, cov, fidelity="quasistatic")
        ok = res.lag <= max_lag
        lc = np.log10(cov["fluidity"])
        edges = np.linspace(lc.min(), lc.max(), 6)
        by = [f"{10 ** a:.2g}-{10 ** b:.2g}: {ok[(lc >= a) & (lc <= b)].mean():.0%}" for a, b in zip(edges, edges[1:])]
        notes.append(f"{name}: QS criterion (lag <= {max_lag:g}, rtol {scene.quasistatic['rtol']:g}) met by "
                     f"{ok.mean():.1%} of {args.coverage} Latin-hypercube samples of the box "
                     f"({int((res.status != 0).sum())} failed, status {sorted(set(res.status.tolist()))}); "
                     "by C1 band: " + ", ".join(by))
    return scene


# ---------------------------------------------------------------------------------------------------
# summary, chart

def summarise(frame):
    import pandas as pd

    f = frame.copy()
    f["group"] = ""
    qs = f["family"] == "quasistatic"
    f.loc[qs, "group"] = np.where(f.loc[qs, "valid"].astype(bool), "valid", "invalid")
    au = f["family"] == "auto"
    f.loc[au, "group"] = f.loc[au, "model"]
    out = []
    C = CLOCK[:-2]
    for (mat, cfg, grp), g in f.groupby(["material", "config", "group"], sort=False):
        ok = g[g["refused"] == ""]
        out.append(dict(
            material=mat, config=cfg, group=grp, n=len(g), refused=int((g["refused"] != "").sum()),
            failed=int((ok["status"].fillna(0) != 0).sum()),
            dt_min_s=ok["dt_s"].min(), dt_max_s=ok["dt_s"].max(),
            err_neck_median=ok["err_neck"].median(), err_neck_max=ok["err_neck"].max(),
            err_temp_max_K=ok["err_temp_K"].max(),
            lag_max=ok["lag"].max() if "lag" in ok else np.nan,
            qs_steps_median=ok["qs_steps"].median() if "qs_steps" in ok else np.nan,
            wall_ms=1e3 * ok["wall_s"].mean(), cpu_ms=1e3 * ok["cpu_s"].mean(),
            batch_wall_ms=1e3 * ok["batch_wall_s"].mean() if "batch_wall_s" in ok else np.nan,
            batch_cpu_ms=1e3 * ok["batch_cpu_s"].mean() if "batch_cpu_s" in ok else np.nan,
            ref_unconverged=int((~ok["ref_converged"].astype(bool)).sum()),
            x_tc1000_median=ok[f"speedup_vs_ref_{C}"].median(), x_tc1000_min=ok[f"speedup_vs_ref_{C}"].min(),
            x_tc50_median=ok[f"speedup_vs_tc50_{C}"].median(), x_tc50_min=ok[f"speedup_vs_tc50_{C}"].min(),
            x_case_median=ok[f"speedup_vs_case_{C}"].median(),
            x_tc1000_batch_median=ok[f"batch_speedup_vs_ref_{C}"].median()))
    table = pd.DataFrame(out)
    table["_order"] = [_order(c, g) for c, g in zip(table["config"], table["group"])]
    table = table.sort_values(["material", "_order"], key=lambda c: c.map(CASES.index) if c.name == "material"
                              else c, kind="stable").drop(columns="_order")
    return table.reset_index(drop=True), f


def _order(cfg, grp):
    if cfg.startswith("dyn t_c/") or cfg.startswith("dyn min("):
        return int(cfg.split("t_c/")[1].split()[0].rstrip(",")) + (0.5 if cfg.startswith("dyn min(") else 0)
    if cfg == "dyn case dt":
        return 5000
    if cfg == "reference":
        return 6000
    if cfg.startswith("qs"):
        return 7000 - np.log10(float(cfg.split("=")[1])) + (0.5 if grp == "invalid" else 0)
    return 8000 + {"quasistatic": 0, "hybrid": 1, "dynamic": 2}.get(grp, 3)


def _style(cfg, grp):
    """(colour, marker, filled) of a configuration in the charts."""
    import matplotlib.pyplot as plt

    if cfg == "reference":
        return "black", "*", True
    if cfg == "dyn case dt":
        return "tab:red", "s", True
    if cfg.startswith("dyn"):
        steps = int(cfg.split("t_c/")[1].split()[0].rstrip(","))
        return plt.get_cmap("viridis")(0.9 * np.log10(steps / 10) / 2.0), "o", "unresolved" not in cfg
    if cfg == "auto":
        return {"quasistatic": "tab:orange", "hybrid": "tab:brown", "dynamic": "tab:pink"}.get(grp, "grey"), "D", True
    r = float(cfg.split("=")[1])
    return plt.get_cmap("plasma")(0.1 + 0.75 * (np.log10(r) + 7) / 4), "^", grp == "valid"


def _label(cfg, grp):
    lab = cfg.replace("dyn ", "dynamic ").replace("qs ", "QS ").replace(" (pulse unresolved)", " (pulse unresolved)")
    return lab + (f" [{grp}]" if grp else "")


def plot(f, summary, path, max_lag, default_rtol):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(18, 11))
    for col, mat in enumerate(CASES):
        for row, (err, goal, unit) in enumerate((("err_neck", NECK_GOAL, "|Δ a/R|"), ("err_temp_K", TEMP_GOAL,
                                                                                     "|ΔT| [K]"))):
            ax = axes[row, col]
            for s in summary[summary["material"] == mat].itertuples():
                g = f[(f["material"] == mat) & (f["config"] == s.config) & (f["group"] == s.group)
                      & np.isfinite(f[CLOCK]) & np.isfinite(f[err])]
                if g.empty:
                    continue
                color, mk, filled = _style(s.config, s.group)
                ax.plot(g[CLOCK], np.maximum(g[err], FLOOR), marker=mk, ms=3.5, ls="none", color=color, alpha=0.3,
                        mfc=color if filled else "none")
                ax.plot(g[CLOCK].mean(), max(g[err].max(), FLOOR), marker=mk, ms=11 if mk == "*" else 8, ls="none",
                        color=color, mfc=color if filled else "none", mew=1.5, label=_label(s.config, s.group))
            ax.axhline(goal, color="k", ls="--", lw=1)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both", lw=0.4)
            ax.set_xlabel(f"{'CPU' if CLOCK == 'cpu_s' else 'wall'} time per simulation [s] (one call, one thread)")
            ax.set_ylabel(f"max over the curve of {unit} vs reference")
            n = f[f["material"] == mat]["sample"].nunique()
            ax.set_title(f"{mat}, {n} samples: {unit} (large: worst sample at mean cost; small: each sample)",
                         fontsize=9)
            if row == 0:
                ax.legend(fontsize=6.5, ncol=2, loc="best", framealpha=0.8)

    ax = axes[0, 2]
    q = f[f["family"] == "quasistatic"]
    for r in RTOLS:
        color, _, _ = _style(f"qs rtol={r:.0e}", "valid")
        for mat, mk in zip(CASES, ("o", "s")):
            g = q[(q["rtol"] == r) & (q["material"] == mat)]
            ax.plot(g["lag"], np.maximum(g["err_neck"], FLOOR), marker=mk, ls="none", color=color, ms=5,
                    mfc=color if mat == CASES[0] else "none", alpha=0.8,
                    label=f"rtol {r:.0e}" if mat == CASES[0] else None)
    for mat, mk in zip(CASES, ("o", "s")):
        g = f[(f["config"] == "auto") & (f["material"] == mat) & (f["group"] == "hybrid")]
        ax.plot(g["lag"], np.maximum(g["err_neck"], FLOOR), marker="D", ls="none", color="tab:brown", ms=5,
                mfc="tab:brown" if mat == CASES[0] else "none",
                label="auto hybrid: lag of its QS tail" if mat == CASES[0] else None)
    finite = q[np.isfinite(q["lag"]) & np.isfinite(q["err_neck"])]
    lo = max(FLOOR, min(finite["lag"].min(), finite["err_neck"].min()) / 2)
    hi = max(finite["lag"].max(), finite["err_neck"].max()) * 2
    ax.plot([lo, hi], [lo, hi], "k-", lw=1, label="y = x")
    ax.axvline(max_lag, color="tab:green", ls=":", label=f"max_lag {max_lag:g}")
    ax.axhline(NECK_GOAL, color="k", ls="--", lw=1, label=f"|Δ a/R| = {NECK_GOAL:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("validity number res.lag of the quasi-static run")
    ax.set_ylabel("max |Δ a/R| vs reference")
    ax.set_title(f"quasi-static error vs its validity number (filled: {CASES[0]}, hollow: {CASES[1]})", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both", lw=0.4)

    ax = axes[1, 2]
    clock = "_" + CLOCK[:-2]
    qcfg = f"qs rtol={default_rtol:.0e}"
    looks = {CASES[0]: {"QS": ("tab:purple", "^"), "auto": ("tab:orange", "D")},
             CASES[1]: {"QS": ("tab:blue", "v"), "auto": ("tab:green", "s")}}
    for mat in CASES:
        m = f[f["material"] == mat]
        for cfg, grp, kind in (("auto", None, "auto"), (qcfg, "valid", "QS"), (qcfg, "invalid", "QS")):
            g = m[(m["config"] == cfg) & ((m["group"] == grp) if grp else True)]
            if g.empty:
                continue
            color, mk = looks[mat][kind]
            fill = grp != "invalid"
            ax.plot(g["p_stiffness"], g[f"speedup_vs_ref{clock}"], marker=mk, ls="none", color=color, ms=7,
                    mfc=color if fill else "none", label=f"{mat} {_label(cfg, grp)} vs t_c/1000")
            ax.plot(g["p_stiffness"], g[f"speedup_vs_tc50{clock}"], marker=mk, ls="none", color=color, ms=4,
                    alpha=0.5, mfc="none",
                    label=f"{mat} {_label(cfg, grp)} vs t_c/50" + (" (= case dt)" if mat == "pa12_e192" else ""))
    ax.axhline(SPEEDUP_GOAL, color="k", ls="--", lw=1, label=f"{SPEEDUP_GOAL:g}x")
    ax.axhline(1.0, color="grey", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("k1 [N/m]")
    ax.set_ylabel(f"speed-up per simulation ({clock[1:]} time ratio, one call each)")
    ax.set_title(f"speed-up per sample: QS (default rtol {default_rtol:.0e}) and auto over dynamic runs",
                 fontsize=9)
    ax.legend(fontsize=6, ncol=1)
    ax.grid(alpha=0.3, which="both", lw=0.4)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 + 2 samples per material, one timing each (≤ 3 min)")
    ap.add_argument("--box", type=int, default=None, help="Latin-hypercube samples over the box (default 16; 6 quick)")
    ap.add_argument("--low", type=int, default=None, help="extra samples with C1 in its lowest decade (8; 2 quick)")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--absorption", choices=("raytrace", "constant"), default=None,
                    help="the case's ray-traced e_abs table (default), or a constant 0.45 (default with --quick: "
                         "the ray tracer takes 10-70 s on a shared machine)")
    ap.add_argument("--max-ref-steps", type=float, default=None,
                    help="step cap of the reference's Δt halving (default 1.6e7; 6e6 quick)")
    ap.add_argument("--coverage", type=int, default=None,
                    help="QS-only samples for the fraction of the box the criterion allows (200; 0 quick)")
    ap.add_argument("--no-probes", dest="probes", action="store_false", help="leave out the fixed probe samples")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    args.box = args.box if args.box is not None else (6 if args.quick else 16)
    args.low = args.low if args.low is not None else (2 if args.quick else 8)
    args.absorption = args.absorption or ("constant" if args.quick else "raytrace")
    args.max_ref_steps = args.max_ref_steps or (6e6 if args.quick else 1.6e7)
    args.coverage = args.coverage if args.coverage is not None else (0 if args.quick else 200)
    args.repeats_dynamic = 1 if args.quick else 2
    args.repeats_qs = 2 if args.quick else 3

    import numba
    import pandas as pd

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # per-core figures
    engine_log = logging.getLogger("sintercal.engine")
    level = engine_log.level
    engine_log.setLevel(logging.ERROR)  # forced-QS validity warnings are the point here: recorded, not logged
    rows, notes = [], []
    start = time.perf_counter()
    load0 = os.getloadavg()[0]
    try:
        max_lag = default_rtol = None
        for name in CASES:
            scene = run_case(name, args, rows, notes)
            max_lag, default_rtol = float(scene.quasistatic["max_lag"]), float(scene.quasistatic["rtol"])
    finally:
        numba.set_num_threads(threads)
        engine_log.setLevel(level)
    frame = pd.DataFrame(rows)
    frame.to_csv(out / "engine_fidelity.csv", index=False, float_format="%.6g")
    converged = frame["ref_converged"].astype(bool)
    summary, f = summarise(frame[converged])
    plot(f, summary, out / "engine_fidelity.png", max_lag, default_rtol)

    cols = ["material", "config", "group", "n", "refused", "failed", "ref_unconverged", "dt_min_s", "dt_max_s",
            "err_neck_median", "err_neck_max", "err_temp_max_K", "lag_max", "wall_ms", "cpu_ms", "batch_cpu_ms",
            "x_tc1000_median", "x_tc1000_min", "x_tc50_median", "x_case_median", "x_tc1000_batch_median"]
    with pd.option_context("display.width", 250, "display.max_columns", 30, "display.max_colwidth", 40):
        print(summary[cols].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    bad = frame[~converged]
    if not bad.empty:
        print(f"\nsamples whose reference is not converged (halving its dt still moves a/R by >= {REF_TOL:g}; "
              f"step cap {args.max_ref_steps:.3g}): left out of the table and chart above")
        show = bad[bad["config"].str.startswith("dyn") | (bad["config"] == "reference") | (bad["config"] == "auto")
                   | (bad["config"] == f"qs rtol={default_rtol:.0e}")]
        print(show[["material", "sample", "stratum", "p_fluidity", "p_stiffness", "config", "dt_s", "model",
                    "lag", "err_neck", "err_temp_K"]].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print()
    for line in notes:
        print("note:", line)
    qs = f[(f["family"] == "quasistatic")]
    C = CLOCK[:-2]
    for mat in CASES:
        v = qs[(qs["material"] == mat) & qs["valid"].astype(bool)]
        n_s = f[f["material"] == mat]["sample"].nunique()
        if v.empty:
            print(f"{mat}: quasi-static criterion met by no sample at any rtol (of {n_s})")
            continue
        print(f"{mat}: quasi-static where valid ({v['sample'].nunique()} of {n_s} samples at some rtol): "
              f"max |Δ a/R| = {v['err_neck'].max():.3g} (goal {NECK_GOAL:g}), max |ΔT| = "
              f"{v['err_temp_K'].max():.3g} K (goal {TEMP_GOAL:g}); {C} time per call vs t_c/1000 >= "
              f"{v[f'speedup_vs_ref_{C}'].min():.0f}x (median {v[f'speedup_vs_ref_{C}'].median():.0f}x; batched "
              f"{v[f'batch_speedup_vs_ref_{C}'].median():.0f}x), vs t_c/50 >= {v[f'speedup_vs_tc50_{C}'].min():.1f}x "
              f"(median {v[f'speedup_vs_tc50_{C}'].median():.1f}x), vs the case dt median "
              f"{v[f'speedup_vs_case_{C}'].median():.1f}x")
    print(f"\nload average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end; "
          f"total {time.perf_counter() - start:.0f} s")
    print(f"written {out / 'engine_fidelity.csv'} and {out / 'engine_fidelity.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
