"""The README of a MercuryDPM export directory: what it holds, units, Δt, how to build and run."""

from __future__ import annotations

from ..config import Case
from .mercurydpm import RUN_COLUMNS, SHARED_COLUMNS, TimeStepCheck


def _check_lines(name: str, check: TimeStepCheck, law: str) -> list[str]:
    if not check.checked:
        return [f"- `{name}`: Δt = {check.dt!r} s, {check.n_steps} steps: the case's own Δt; the case was "
                f"calibrated with the `{law}` law, which is MercuryDPM's explicit update, so nothing to check."]
    lines = [f"- `{name}`: Δt = {check.dt!r} s (the case's Δt / {check.divisor}), {check.n_steps} steps. "
             f"At the posterior median, our engine's explicit `mercurydpm` law at this Δt is within "
             f"|Δ a/R| = {check.max_neck_error:.3g} (tolerance {check.neck_tolerance:g}) and |Δ T| = "
             f"{check.max_temperature_error_K:.3g} K (tolerance {check.temperature_tolerance_K:g} K) of the "
             f"calibrated `{law}` curve at every measured time. Step sizes tried:"]
    lines += [f"  - Δt = {dt:.6g} s ({n} steps): |Δ a/R| {en:.3g}, |Δ T| {et:.3g} K" for dt, n, en, et in check.tried]
    return lines


def readme_text(case: Case, law: str, scenes: dict, checks: dict, n_draws: int) -> str:
    """README.md of an export of ``case`` (``scenes``/``checks`` by experiment name)."""
    files = list(scenes)
    pfile = "parameters.txt" if len(files) == 1 else f"parameters_{files[0]}.txt"
    shared = "\n".join(f"| `{n}` | {u} | {m} |" for n, u, _, m in SHARED_COLUMNS)
    runs = "\n".join(f"| `{n}` | {u} | {m} |" for n, u, _, m in RUN_COLUMNS)
    checks_md = "\n".join(line for name in files for line in _check_lines(name, checks[name], law))
    plural = "one parameter file per experiment" if len(files) > 1 else "the parameter file"
    return f"""# MercuryDPM export of case `{case.name}`

Written by `sintercal export mercurydpm`. {case.description or ''}

| file | what |
|---|---|
| `SintercalPair.cpp` | the particle pair: MercuryDPM's SinterLin species and explicit update, with the heat balance, laser heating, expansion and softening of sintercal's engine |
| `SintercalBed.cpp` | a small bed: particles settled under gravity on a wall, heated by a scanned laser spot; writes the densification over time |
| `SintercalParameters.h` | the reader of the parameter files |
| `SintercalSpecies.h` | the calibrated species and the drivers' shared settings |
| `CMakeLists.txt` | the CMake entry of both drivers |
| {', '.join(f'`parameters{"" if len(files) == 1 else "_" + f}.txt`' for f in files)} | {plural}: run 0 is the posterior median, runs 1 to {n_draws} are posterior draws |

## Build

With a MercuryDPM source tree `$MERCURY` (tested: the `kuwt/MercuryDPM_fork` tree with the sinter
species; it needs `cmake`, `g++` and `gfortran`) and a build directory `$BUILD`:

    mkdir -p $MERCURY/Drivers/Sintercal
    cp SintercalPair.cpp SintercalBed.cpp SintercalParameters.h SintercalSpecies.h CMakeLists.txt $MERCURY/Drivers/Sintercal/
    echo 'add_subdirectory(Sintercal)' >> $MERCURY/Drivers/CMakeLists.txt
    cmake -S $MERCURY -B $BUILD -DCMAKE_BUILD_TYPE=Release
    make -C $BUILD -j2 SintercalPair SintercalBed

## Run

    $BUILD/Drivers/Sintercal/SintercalPair {pfile} 0 median.csv     # posterior median
    for k in $(seq 1 {n_draws}); do $BUILD/Drivers/Sintercal/SintercalPair {pfile} $k draw_$k.csv; done
    $BUILD/Drivers/Sintercal/SintercalBed {pfile} 0 bed.csv 100      # 100 particles

The pair writes `step,time_s,neck_ratio,temperature_p1_K,temperature_p2_K,overlap_m,plastic_overlap_m`
at the file's `outputSteps` (the steps around every measured time and a uniform grid); `neck_ratio`
is a/R = √(δ/R̄), as every MercuryDPM sinter driver prints it. The bed writes
`time_s,stage,contacts,neck_ratio,solid_fraction,bed_height_m,mean_temperature_K,max_temperature_K,spot_x_m,spot_y_m`;
its arguments after the particle count are the settling time [s], the sintering time [s] and the
spot radius in particle radii.

## Time step

{checks_md}

The check is made at the posterior median; the draws run at the same Δt.

## Units and names

SI units, temperatures in kelvin. Names are MercuryDPM's setters of
`ThermalSinterLinFrictionReversibleAdhesiveSpecies` (k1 = `loadingStiffness` in N/m, δc =
`separationDis` a length in m, f_s = `sinterAdhesion` = sinter_adhesion_ratio·k1 in N/m, the pull
f_s·D with D = 2R* = R0; `dissipation` γn is set directly, from the restitution and the particle
mass).

Shared by every run:

| key | unit | meaning |
|---|---|---|
{shared}
| `density` | kg/m^3 | density |
| `sinterType` | - | MercuryDPM's SINTER_APPROACH |

Per run (one row of `run`):

| key | unit | meaning |
|---|---|---|
{runs}

## What is not exported

The laws MercuryDPM has no species for (`kinetic`, `paper`) are refused. MercuryDPM's own laser
drivers impose a temperature history; these drivers integrate sintercal's heat balance instead, so
their temperatures follow the calibration. Details: docs/export.md of sintercal.
"""
