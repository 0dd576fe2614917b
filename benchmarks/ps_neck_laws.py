"""Which neck law the PS data admit: a diagnostic fit outside the engine.

The joint kinetic PS case (one shared parameter set for the five energies) misses at least one PS
neck by more than 0.02 in a/R. This script asks whether any law of the same families could do
better, with the temperature taken from the data's curves instead of the engine's heat balance
(which can only make the fit worse). The laws are candidate families the engine does not have
(that is the question), with WLF in its textbook form; the material's constants and the chamber
temperature are read from ``config/materials/ps.yaml`` and the PS case files:

1. **Shape, per energy**: the neck as x^n = x0^n + k (t - tau (1 - e^(-t/tau))) -- a power law
   with a smooth onset, free rate k and onset tau for each energy, n in {2 (Frenkel), 3, 5, 7
   (the paper's visco-elastic stage)}. The best RMSE any rate history of that shape reaches.
2. **Joint, shared parameters**: one WLF viscosity (eta_g, T_g; universal C1, C2) for all five
   energies, driving either Frenkel (x^2) or the paper's stage 2 (x^7) through a neck temperature
   T_n = T_base + dT, with the excess dT relaxing (time constant tau) to b E_in during the pulse.
   T_base is the chamber (a hot spot independent of the particle) or the measured pair temperature
   (a hot spot on top of the particle's own heating). Four shared parameters, fitted by
   differential evolution (seeded). One more x^7 variant drains the hot spot through the neck, a
   constriction whose thermal resistance falls as 1/a: dT relaxes to b E_in R0/a.
3. **An adhesive visco-elastic neck**, six shared parameters: x^3 following the creep compliance
   of the polymer (JKR at zero load), a power-law transition to a rubbery plateau and terminal
   flow, in WLF-reduced time at the chamber temperature plus the hot spot.
4. **A fifth or sixth shared parameter** on the best joint fit (x^7, chamber + hot spot): WLF's C2
   free; the exponent n of x^n free; an equilibrium neck x_eq = s dT that the rate approaches as
   1 - (x/x_eq)^q (a self-limiting neck).
5. **A diagnostic that a transferable model cannot use**: the best joint fit with one free energy
   factor per pair (5 nuisance parameters), i.e. how well the law could do if each pair absorbed
   its own share of the beam.
6. **The data's own x^7 rate**: the least-squares slope of (a/R)^7 against time in four windows of
   the pulse, per energy. Under the x^7 law with a rate set by the neck temperature, that slope can
   only rise while the neck heats; the table shows where it falls.

Writes ``benchmarks/out/ps_neck_laws.csv`` (one row per fit and energy: ``fit, law,
temperature, energy_uJ, rmse, parameters, at_bound``, the last naming any fitted value that sits
on its box's edge), ``ps_neck_laws_rates.csv`` (``energy_uJ, window_start_s, window_end_s,
x7_rate_1_s``) and ``ps_neck_laws.png``; prints the tables. Usage:
``python benchmarks/ps_neck_laws.py [--quick]`` (quick: fewer optimiser generations).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit
from scipy.optimize import differential_evolution, least_squares

from sintercal.config import load_case
from sintercal.config.loader import load_material

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"
DATA = REPO / "data" / "experimental"
ENERGIES_UJ = (19, 21, 23, 25, 27)
# the material and the chamber as the cases have them (config/materials/ps.yaml, the PS cases);
# the kernels below read these as compile-time constants, so they are compiled afresh each run
# (no numba cache that could keep the values of an edited material file)
_PS = load_material("ps", REPO / "config" / "materials")
_CHAMBERS_C = {load_case(REPO / "config" / "cases" / f"ps_e{e}.yaml").scene.chamber_temperature_C
               for e in ENERGIES_UJ}
if len(_CHAMBERS_C) != 1:
    raise SystemExit(f"the PS cases' chamber temperatures differ ({sorted(_CHAMBERS_C)} degC): "
                     "this script assumes one chamber")
RADIUS_M = _PS["radius_m"]                    # m, particle radius
SURFACE_TENSION = _PS["surface_tension_N_m"]  # N/m
WLF_C1, WLF_C2 = _PS["viscosity"]["wlf_c1"], _PS["viscosity"]["wlf_c2_K"]  # universal WLF constants
CHAMBER_K = _CHAMBERS_C.pop() + 273.15        # K
T_G_K = _PS["viscosity"]["reference_temperature_C"] + 273.15  # K, WLF's reference: PS's glass transition
DELTA_C_OVER_R = 10 ** -0.7  # stage-2 delta_c / R0 (trades off exactly with eta_g)
GRID = np.linspace(0.0, 0.9, 1801)  # s: the pulse (0.8 s) and the last measured neck points


def load():
    necks, temps = [], []
    for e in ENERGIES_UJ:
        n = pd.read_csv(DATA / f"ps_e{e}_neck.csv", comment="#")
        t = pd.read_csv(DATA / f"ps_e{e}_temperature.csv", comment="#")
        necks.append((n["time_s"].to_numpy(), n["neck_ratio"].to_numpy()))
        temps.append(np.interp(GRID, t["time_s"], t["temperature_C"]) + 273.15)
    return necks, np.array(temps)


def shape_fits(necks):
    """Per-energy free fits of the power-law family (fit 1)."""
    rows = []
    for e, (t, x) in zip(ENERGIES_UJ, necks):
        for n in (2, 3, 5, 7):
            def residual(p, n=n, t=t, x=x):
                k, tau = 10.0 ** p[0], 10.0 ** p[1]
                return (x[0] ** n + k * (t - tau * (1.0 - np.exp(-t / tau)))) ** (1.0 / n) - x
            best = min((least_squares(residual, [a, -2.0], bounds=([-8, -4], [3, 0]))
                        for a in (-4.0, -2.0, 0.0)), key=lambda r: r.cost)
            rows.append({"fit": "shape, per energy", "law": f"x^{n}", "temperature": "free rate",
                         "energy_uJ": e, "rmse": float(np.sqrt(np.mean(best.fun ** 2))),
                         "parameters": json.dumps({"log10_k": round(best.x[0], 4),
                                                   "log10_tau_s": round(best.x[1], 4)})})
    return rows


@njit
def _curves(log_eta_g, b, log_tau, t_g, c2, n_law, x_eq_per_K, q_eq, on_measured, zone, temps, x0,
            energies, grid):
    """Necks x^n = x0^n + k int gamma / (eta(T_n) R0) dt (Frenkel for n = 2, the paper's stage 2
    for n = 7) at the neck temperature T_n = T_base + dT, the excess dT relaxing (tau) to
    b E_in (R0/a)^zone; with ``x_eq_per_K`` > 0 the rate falls as 1 - (x / x_eq)^q_eq towards an
    equilibrium neck x_eq = x_eq_per_K dT."""
    tau = 10.0 ** log_tau
    k = 1.0 if n_law == 2.0 else 63.0 * np.pi ** 3 / 64.0 * DELTA_C_OVER_R ** 2
    out = np.empty((energies.size, grid.size))
    for j in range(energies.size):
        x = x0[j]
        excess = 0.0
        out[j, 0] = x
        for i in range(grid.size - 1):
            dt = grid[i + 1] - grid[i]
            # zone 1: a constriction, the excess drains through the neck (resistance ~ 1/a)
            excess += (b * energies[j] / x ** zone - excess) * (1.0 - np.exp(-dt / tau))
            d = (temps[j, i] if on_measured else CHAMBER_K) + excess - t_g
            d = max(d, -c2 + 1.0)
            eta = 10.0 ** (log_eta_g - WLF_C1 * d / (c2 + d))
            rate = SURFACE_TENSION / (eta * RADIUS_M)
            if x_eq_per_K > 0.0:
                x_eq = x_eq_per_K * excess
                rate *= max(0.0, 1.0 - (x / x_eq) ** q_eq) if x_eq > 0.0 else 0.0
            x = min((x ** n_law + k * rate * dt) ** (1.0 / n_law), 1.26)
            out[j, i + 1] = x
    return out


#: the joint fits: (fit, law, temperature, on_measured, zone, extra parameters and their bounds,
#: per-pair energy factors); the four shared parameters are eta_g, the hot spot per uJ, its time
#: constant and T_g
JOINT_FITS = [
    ("joint, 4 shared", "x^2", "chamber + hot spot", False, 0, {}, False),
    ("joint, 4 shared", "x^2", "measured + hot spot", True, 0, {}, False),
    ("joint, 4 shared", "x^7", "chamber + hot spot", False, 0, {}, False),
    ("joint, 4 shared", "x^7", "measured + hot spot", True, 0, {}, False),
    ("joint, 4 shared", "x^7", "chamber + hot spot ~ R0/a", False, 1, {}, False),
    ("joint, 5 shared", "x^7, WLF C2 free", "chamber + hot spot", False, 0,
     {"wlf_c2_K": (10.0, 150.0)}, False),
    ("joint, 5 shared", "x^n, n free", "chamber + hot spot", False, 0, {"n": (3.0, 15.0)}, False),
    ("joint, 6 shared", "x^7 to an equilibrium neck", "chamber + hot spot", False, 0,
     {"x_eq_per_K": (0.002, 0.2), "q_eq": (0.05, 10.0)}, False),
    ("joint, 4 shared + 5 per pair", "x^7", "chamber + hot spot, energy factor per pair", False, 0, {},
     True),
]
SHARED_BOUNDS = [(-20, 25), (0.01, 40), (-4, 0), (300, 600)]
FACTOR_BOUNDS = (0.5, 2.0)


def at_bounds(values, bounds, labels) -> str:
    """The labels of the fitted values within 0.1 % of the box width of a bound (space-separated):
    a fit limited by its box, not by the data."""
    return " ".join(label for v, (lo, hi), label in zip(values, bounds, labels)
                    if min(v - lo, hi - v) < 1e-3 * (hi - lo))


def joint_fits(necks, temps, maxiter):
    """Shared WLF viscosity and hot spot for the five energies (fits 2, 4 and 5)."""
    x0 = np.array([x[0] for _, x in necks])
    energies = np.array(ENERGIES_UJ, dtype=float)
    rows = []
    for fit, law, temperature, on_measured, zone, extra, per_pair in JOINT_FITS:
        n_law = 2.0 if law == "x^2" else 7.0
        names = list(extra)
        bounds = SHARED_BOUNDS + list(extra.values()) + [FACTOR_BOUNDS] * (len(necks) if per_pair else 0)

        def residuals(p, names=names, n_law=n_law, on_measured=on_measured, zone=zone, per_pair=per_pair):
            more = dict(zip(names, p[4:4 + len(names)]))
            factors = np.asarray(p[4 + len(names):]) if per_pair else np.ones(1)
            scaled = energies * factors / factors.mean()  # the mean factor trades with the hot spot
            c = _curves(p[0], p[1], p[2], p[3], more.get("wlf_c2_K", WLF_C2), more.get("n", n_law),
                        more.get("x_eq_per_K", 0.0), more.get("q_eq", 1.0), on_measured, zone, temps,
                        x0, scaled, GRID)
            return [np.interp(t, GRID, c[j]) - x for j, (t, x) in enumerate(necks)]

        def cost(p, residuals=residuals):
            return float(sum(np.sum(r ** 2) for r in residuals(p)))

        res = differential_evolution(cost, bounds, seed=0, popsize=20 if len(bounds) <= 6 else 15,
                                     maxiter=maxiter, tol=1e-8, polish=True)
        labels = ["log10_eta_g_Pa_s", "dT_per_uJ_K", "log10_tau_s", "T_g_K"] + names
        values = np.array(res.x)
        if per_pair:
            labels += [f"energy_factor_{e}uJ" for e in ENERGIES_UJ]
        limited = at_bounds(values, bounds, labels)
        if per_pair:
            values[4 + len(names):] /= values[4 + len(names):].mean()
        params = dict(zip(labels, np.round(values, 4).tolist()))
        for e, r in zip(ENERGIES_UJ, residuals(res.x)):
            rows.append({"fit": fit, "law": law, "temperature": temperature, "energy_uJ": e,
                         "rmse": float(np.sqrt(np.mean(r ** 2))), "parameters": json.dumps(params),
                         "at_bound": limited})
    return rows


#: windows of the pulse [s] over which the data's x^7 rate is measured
RATE_WINDOWS = ((0.0, 0.1), (0.1, 0.3), (0.3, 0.55), (0.55, 0.8))


def x7_rates(necks):
    """Least-squares slope [1/s] of (a/R)^7 against time in each of :data:`RATE_WINDOWS` (fit 6)."""
    rows = []
    for e, (t, x) in zip(ENERGIES_UJ, necks):
        for start, end in RATE_WINDOWS:
            inside = (t >= start) & (t <= end)
            rows.append({"energy_uJ": e, "window_start_s": start, "window_end_s": end,
                         "x7_rate_1_s": float(np.polyfit(t[inside], x[inside] ** 7, 1)[0])})
    return rows


@njit
def _adhesive_curves(log_x_n, slope, log_tau_g, log_flow, b, log_tau, x0, energies, grid):
    """An adhesive visco-elastic neck: at zero load the contact radius of an adhesive sphere pair
    goes as a^3 ~ gamma R^2 J(t) (JKR with the creep compliance J), so x^3 - x0^3 = x_N^3 [u^m /
    (1 + u^m) + u / r]: a power-law transition (slope m) to a rubbery plateau x_N, then terminal
    flow; u = reduced time / tau_g, shifted by WLF (universal C1, C2, T_g = 100 degC) at the
    chamber temperature plus the hot spot."""
    tau = 10.0 ** log_tau
    x_n3 = (10.0 ** log_x_n) ** 3
    flow = 10.0 ** log_flow
    out = np.empty((energies.size, grid.size))
    for j in range(energies.size):
        excess = 0.0
        reduced = 0.0
        out[j, 0] = x0[j]
        for i in range(grid.size - 1):
            dt = grid[i + 1] - grid[i]
            excess += (b * energies[j] - excess) * (1.0 - np.exp(-dt / tau))
            d = max(CHAMBER_K + excess - T_G_K, -WLF_C2 + 1.0)
            reduced += dt * 10.0 ** (WLF_C1 * d / (WLF_C2 + d))
            u = reduced / 10.0 ** log_tau_g
            um = u ** slope
            out[j, i + 1] = min((x0[j] ** 3 + x_n3 * (um / (1.0 + um) + u / flow)) ** (1.0 / 3.0), 1.26)
    return out


def adhesive_fit(necks, maxiter):
    """The adhesive visco-elastic neck of :func:`_adhesive_curves`, six shared parameters (fit 3)."""
    x0 = np.array([x[0] for _, x in necks])
    energies = np.array(ENERGIES_UJ, dtype=float)

    def residuals(p):
        c = _adhesive_curves(*p, x0, energies, GRID)
        return [np.interp(t, GRID, c[j]) - x for j, (t, x) in enumerate(necks)]

    def cost(p):
        return float(sum(np.sum(r ** 2) for r in residuals(p)))

    bounds = [(-1.5, 0.2), (0.1, 2.0), (-10, 10), (-3, 8), (0.5, 6), (-4, 0)]
    res = differential_evolution(cost, bounds, seed=0, popsize=30, maxiter=maxiter, tol=1e-10, polish=True)
    labels = ("log10_x_plateau", "slope", "log10_tau_g_s", "log10_flow_ratio", "dT_per_uJ_K", "log10_tau_s")
    params = dict(zip(labels, np.round(res.x, 4).tolist()))
    return [{"fit": "joint, 6 shared", "law": "adhesive x^3 ~ J(t)", "temperature": "chamber + hot spot",
             "energy_uJ": e, "rmse": float(np.sqrt(np.mean(r ** 2))), "parameters": json.dumps(params),
             "at_bound": at_bounds(res.x, bounds, labels)}
            for e, r in zip(ENERGIES_UJ, residuals(res.x))]


def chart(table, rates, path):
    """Left: neck RMSE per energy of every fit; right: the data's x^7 rate per window of the pulse,
    over its peak."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_rate) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [1.6, 1]})
    colours = plt.get_cmap("tab20").colors
    for k, ((fit, law, temp), g) in enumerate(table.groupby(["fit", "law", "temperature"], sort=False)):
        ax.plot(g["energy_uJ"], g["rmse"], "o-" if fit.startswith("joint") else "s--", ms=4,
                color=colours[k % len(colours)], label=f"{fit}: {law}, {temp}")
    ax.axhline(0.02, color="k", lw=0.8, ls=":", label="target 0.02")
    ax.set_yscale("log")
    ax.set_xlabel("laser energy [uJ]")
    ax.set_ylabel("neck RMSE a/R [-]")
    ax.set_title("best fit of each law family")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=2, frameon=False)
    for e, g in rates.groupby("energy_uJ"):
        mid = 0.5 * (g["window_start_s"] + g["window_end_s"])
        ax_rate.plot(mid, g["x7_rate_1_s"] / g["x7_rate_1_s"].max(), "o-", label=f"{e} uJ")
    ax_rate.set_ylim(0.0, 1.05)
    ax_rate.set_xlabel("time, window centre [s] (pulse 0-0.8 s)")
    ax_rate.set_ylabel("data's d(a/R)^7/dt over its peak [-]")
    ax_rate.set_title("the measured rate falls while the pair heats")
    ax_rate.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    necks, temps = load()
    maxiter = 60 if args.quick else 300
    table = pd.DataFrame(shape_fits(necks) + joint_fits(necks, temps, maxiter) + adhesive_fit(necks, maxiter))
    rates = pd.DataFrame(x7_rates(necks))
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "ps_neck_laws.csv", index=False, float_format="%.6g")
    rates.to_csv(OUT / "ps_neck_laws_rates.csv", index=False, float_format="%.6g")
    chart(table, rates, OUT / "ps_neck_laws.png")
    wide = table.pivot_table(index=["fit", "law", "temperature"], columns="energy_uJ", values="rmse",
                             sort=False)
    print(wide.round(4).to_string())
    print("\nthe data's x^7 rate [1/s] per window of the pulse [s], and its last window over its peak:")
    wide_rates = rates.pivot_table(index="energy_uJ", columns=["window_start_s", "window_end_s"],
                                   values="x7_rate_1_s")
    wide_rates[("last / peak", "")] = wide_rates.iloc[:, -1] / wide_rates.max(axis=1)
    print(wide_rates.to_string(float_format=lambda v: f"{v:.3g}"))
    print("\nparameters of the joint fits:")
    for key, g in table[table["fit"].str.startswith("joint")].groupby(["law", "temperature"], sort=False):
        limited = g["at_bound"].iloc[0]
        print(" ", *key, g["parameters"].iloc[0], f"AT BOUND: {limited}" if limited else "")


if __name__ == "__main__":
    main()
