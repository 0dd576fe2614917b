"""MercuryDPM export: build the exported drivers in a MercuryDPM tree and compare them with our engine.

For each case: ``sintercal export mercurydpm results/<case>`` (median and N posterior draws), the
drivers copied into ``<mercury>/Drivers/Sintercal`` (and ``add_subdirectory(Sintercal)`` added to
``Drivers/CMakeLists.txt`` once), built in ``<build>`` (configured there if it has no CMakeCache),
then per experiment:

* **parity**: MercuryDPM's run 0 (the posterior median) against our explicit ``mercurydpm`` law at
  the exported Δt, at every output row: max |Δ a/R| and max |Δ T| (both particles);
* **calibrated**: run 0 against the calibrated curve (the case's law and fidelity) at the measured
  times: a/R at the neck's, the temperatures at the temperature's;
* **draws**: the 5-95 % band of the N draws' MercuryDPM curves at the measured times, and the
  fraction of those times at which it contains the median of our predictive band
  (results/<case>/predictive.csv; to that file's 12 significant digits, since a band can have zero
  width: every isothermal draw ends at the plastic cap);
* the MercuryDPM wall time of run 0 and the Δt and step count it ran.

With ``--bed``, the bed driver runs on the first laser case's median; its densification curve is
written as CSV and drawn (``--bed-figure``).

Usage::

    python benchmarks/mercurydpm_export.py --mercury SRC --build BUILD [--cases pa12_isothermal pa12_e192 ps_e23]
        [--results results] [--draws 10] [--bed] [--bed-figure docs/figures/mercurydpm_bed.png]

Prints a table and writes ``<out>/mercurydpm_export.csv`` (one row per case and experiment; default
``benchmarks/out/mercurydpm_export/``) and, with ``--bed``, ``<out>/mercurydpm_bed.csv`` and ``<out>/bed.csv``.
MercuryDPM itself is never part of this repository: pass a tree of your own (docs/export.md says
which one was used and how it was built).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import filecmp  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sintercal.cli import main as sintercal_main  # noqa: E402
from sintercal.commands.export import DRIVER_FILES  # noqa: E402
from sintercal.commands.simulate import _read_calibrated  # noqa: E402
from sintercal.config import load_case  # noqa: E402
from sintercal.engine import build_scene, model_values, simulate  # noqa: E402
from sintercal.export import mercurydpm as X  # noqa: E402
from sintercal.io.absorption import read_table  # noqa: E402

HERE = Path(__file__).resolve().parent
KELVIN = 273.15


def install_drivers(export_dir: Path, mercury: Path, build: Path) -> float:
    """Copy the drivers into the tree, configure if needed, build both; returns the build's wall time."""
    target = mercury / "Drivers" / "Sintercal"
    target.mkdir(exist_ok=True)
    for name in DRIVER_FILES:
        src, dst = export_dir / name, target / name
        if dst.is_symlink() or not dst.exists() or not filecmp.cmp(src, dst, shallow=False):
            dst.unlink(missing_ok=True)
            shutil.copyfile(src, dst)
    listing = mercury / "Drivers" / "CMakeLists.txt"
    if "add_subdirectory(Sintercal)" not in listing.read_text():
        with listing.open("a") as f:
            f.write("\nadd_subdirectory(Sintercal)\n")
    build.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if not (build / "CMakeCache.txt").exists():
        subprocess.run(["cmake", str(mercury), "-DCMAKE_BUILD_TYPE=Release"], cwd=build, check=True)
    else:
        subprocess.run(["cmake", "."], cwd=build, check=True, capture_output=True)
    subprocess.run(["make", "-j2", "SintercalPair", "SintercalBed"], cwd=build, check=True)
    return time.perf_counter() - start


def run_driver(exe: Path, pfile: Path, run: int, out: Path) -> float:
    """Run the pair driver once; its wall time [s]."""
    start = time.perf_counter()
    subprocess.run([str(exe), str(pfile), str(run), str(out)], check=True, capture_output=True)
    return time.perf_counter() - start


def compare(case_name: str, results: Path, out: Path, exe: Path, draws: int) -> list[dict]:
    case = load_case(Path("config/cases") / f"{case_name}.yaml")
    from sintercal.config import uses_traced_absorption

    table = read_table(results / "calibration.h5", group="absorption_fit") if uses_traced_absorption(case) else None
    median, _ = _read_calibrated(str(results / "posterior_summary.csv"), case, "q50", 0)
    predictive = pd.read_csv(results / "predictive.csv") if (results / "predictive.csv").exists() else None
    rows = []
    for exp in case.experiments:
        name = exp.name
        pfile = out / ("parameters.txt" if len(case.experiments) == 1 else f"parameters_{name}.txt")
        f = X.read_parameter_file(pfile)
        dt = f["scalars"]["timeStep"]
        scene = build_scene(case, experiment=name, absorption=table)
        values = model_values(case, median, name)
        exported = X.with_time_step(scene, dt, f["arrays"]["outputSteps"].astype(np.int64))
        engine = simulate(exported, values, n=1, law="mercurydpm", fidelity="dynamic")
        curves = []
        wall = run_driver(exe, pfile, 0, out / f"{name}_run0.csv")
        curves.append(pd.read_csv(out / f"{name}_run0.csv"))
        m = curves[0]
        if not np.array_equal(m.step.to_numpy(), exported.out_steps):
            raise SystemExit(f"{pfile}: the driver's rows are not the file's outputSteps")
        row = {"case": case_name, "experiment": name, "law": scene.law, "dt_s": dt,
               "steps": int(f["scalars"]["numberOfTimeSteps"]), "mercurydpm_wall_s": wall,
               "parity_max_d_neck": float(np.max(np.abs(m.neck_ratio - engine.neck_ratio[0]))),
               "parity_max_d_T_K": float(max(np.max(np.abs(m[f"temperature_p{k + 1}_K"] - engine.temperature_K[0, k]))
                                             for k in range(2)))}
        times = X.measured_times(exp)
        ref = simulate(scene, values, n=1)
        tn = times["neck_ratio"]
        row["calibrated_max_d_neck"] = float(np.max(np.abs(np.interp(tn, m.time_s, m.neck_ratio)
                                                           - np.interp(tn, ref.times_s, ref.neck_ratio[0]))))
        if "temperature" in times and scene.heat:
            tt = times["temperature"]
            row["calibrated_max_d_T_K"] = float(max(np.max(np.abs(
                np.interp(tt, m.time_s, m[f"temperature_p{k + 1}_K"]) - np.interp(tt, ref.times_s, ref.temperature_K[0, k])))
                for k in range(2)))
        for k in range(1, draws + 1):
            run_driver(exe, pfile, k, out / f"{name}_run{k}.csv")
            curves.append(pd.read_csv(out / f"{name}_run{k}.csv"))
        if draws and predictive is not None:
            for obs, column in (("neck_ratio", "neck_ratio"), ("temperature", None)):
                if obs not in times or (obs == "temperature" and not scene.heat):
                    continue
                t = times[obs]
                if column is None:  # the predictive temperature is the pair's mean, in degC
                    band = np.array([np.interp(t, c.time_s, 0.5 * (c.temperature_p1_K + c.temperature_p2_K)) - KELVIN
                                     for c in curves[1:]])
                else:
                    band = np.array([np.interp(t, c.time_s, c[column]) for c in curves[1:]])
                lo, hi = np.quantile(band, [0.05, 0.95], axis=0)
                p = predictive[(predictive.series == f"{name}.{obs}") & (predictive.grid == "data")]
                q50 = np.interp(t, p.time_s, p.q50)
                tol = 1e-11 * np.maximum(np.abs(q50), 1.0)  # predictive.csv's 12 significant digits
                row[f"draws_contain_predictive_median_{obs}"] = float(np.mean((lo - tol <= q50) & (q50 <= hi + tol)))
        rows.append(row)
    return rows


def bed(exe: Path, pfile: Path, out: Path, figure: Path | None, n: int, settle: float, sinter: float) -> dict:
    start = time.perf_counter()
    subprocess.run([str(exe), str(pfile), "0", str(out), str(n), str(settle), str(sinter)], check=True,
                   capture_output=True)
    wall = time.perf_counter() - start
    b = pd.read_csv(out)
    s = b[b.stage == "sinter"]
    if figure is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        sys.path.insert(0, str(HERE))
        from charts import save_chart

        fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
        t = (s.time_s - s.time_s.iloc[0]) * 1e3
        ax[0].plot(t, s.solid_fraction)
        ax[0].set(xlabel="time after settling [ms]", ylabel="solid fraction [-]")
        ax[1].plot(t, s.neck_ratio)
        ax[1].set(xlabel="time after settling [ms]", ylabel="mean a/R of the contacts [-]")
        ax[2].plot(t, s.max_temperature_K - KELVIN, label="hottest particle")
        ax[2].plot(t, s.mean_temperature_K - KELVIN, label="bed mean")
        ax[2].set(xlabel="time after settling [ms]", ylabel="temperature [°C]")
        ax[2].legend()
        fig.suptitle(f"MercuryDPM bed ({n} particles), {pfile.parent.name} posterior median, scanned spot")
        save_chart(fig, figure)
    return {"particles": n, "wall_s": wall, "sinter_s": float(s.time_s.iloc[-1] - s.time_s.iloc[0]),
            "solid_fraction_start": float(s.solid_fraction.iloc[0]), "solid_fraction_end": float(s.solid_fraction.iloc[-1]),
            "neck_start": float(s.neck_ratio.iloc[0]), "neck_end": float(s.neck_ratio.iloc[-1]),
            "max_T_C": float(s.max_temperature_K.max() - KELVIN)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mercury", type=Path, required=True, help="MercuryDPM source tree (with the sinter species)")
    ap.add_argument("--build", type=Path, required=True, help="its build directory (configured here if empty)")
    ap.add_argument("--results", type=Path, default=Path("results"), help="the pipeline's results directory")
    ap.add_argument("--cases", nargs="+", default=["pa12_isothermal", "pa12_e192", "ps_e23"])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--out", type=Path, default=HERE / "out" / "mercurydpm_export")
    ap.add_argument("--bed", action="store_true", help="also run the bed driver on the first laser case")
    ap.add_argument("--bed-particles", type=int, default=100)
    ap.add_argument("--bed-settle", type=float, default=0.05, help="settling time [s]")
    ap.add_argument("--bed-sinter", type=float, default=0.02, help="sintering time [s]")
    ap.add_argument("--bed-figure", type=Path, default=None)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    exports = {}
    for name in args.cases:
        exports[name] = args.out / name
        start = time.perf_counter()
        if sintercal_main(["export", "mercurydpm", str(args.results / name), "--out", str(exports[name]),
                           "--draws", str(args.draws)]) != 0:
            raise SystemExit(f"export of {name} failed")
        print(f"exported {name} in {time.perf_counter() - start:.1f} s", flush=True)
    build_s = install_drivers(exports[args.cases[0]], args.mercury, args.build)
    print(f"drivers built in {build_s:.1f} s", flush=True)
    exe = args.build / "Drivers" / "Sintercal" / "SintercalPair"
    rows = []
    for name in args.cases:
        rows += compare(name, args.results / name, exports[name], exe, args.draws)
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "mercurydpm_export.csv", index=False, float_format="%.6g")
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(table.to_string(index=False))
    if args.bed:
        laser = next((n for n in args.cases if load_case(Path("config/cases") / f"{n}.yaml").scene.heat), None)
        if laser is None:
            raise SystemExit("--bed needs a laser case among --cases")
        pfiles = sorted(exports[laser].glob("parameters*.txt"))
        result = bed(args.build / "Drivers" / "Sintercal" / "SintercalBed", pfiles[0], args.out / "bed.csv",
                     args.bed_figure, args.bed_particles, args.bed_settle, args.bed_sinter)
        print("bed:", result)
        pd.DataFrame([result]).to_csv(args.out / "mercurydpm_bed.csv", index=False, float_format="%.6g")


if __name__ == "__main__":
    main()
