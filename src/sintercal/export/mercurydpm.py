"""A calibrated case as MercuryDPM input: species values, a checked time step, a parameter file.

What MercuryDPM runs is its SinterLin species (``ThermalSinterLinFrictionReversibleAdhesiveSpecies``)
with an explicit plastic-overlap update, i.e. our ``mercurydpm`` law (docs/model.md section 2). So:

- a ``mercurydpm`` case exports as it was calibrated, at the case's own Δt;
- a ``mercurydpm_stable`` case (implicit δp update, which MercuryDPM's kernel does not have) exports
  at a Δt at which our explicit law reproduces the calibrated curve within a tolerance at the measured
  times (:func:`check_time_step`), or is refused, naming the step sizes tried and their errors;
- the ``kinetic`` and ``paper`` laws have no MercuryDPM species and are refused (:func:`exportable_law`).

Every value written is the engine's own parameter row (:meth:`sintercal.engine.PairScene.matrix`),
so the driver receives exactly what our engine integrates; names are MercuryDPM's setters', units SI
(docs/export.md).
"""

from __future__ import annotations

import logging
import math
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import Case, Experiment
from ..engine import PairScene, simulate
from ..engine import layout as L
from ..engine.scene import step_count
from ..errors import SintercalError

#: parameter-file format written by :func:`write_parameter_file` and read by the drivers
FORMAT = "sintercal-mercurydpm 1"
#: the explicit law MercuryDPM's kernel integrates, and the laws that export through it
EXPLICIT_LAW = "mercurydpm"
STABLE_LAW = "mercurydpm_stable"
#: MercuryDPM's SINTER_APPROACH for our sinter types ("none": FRENKEL with sinter rate 0 grows nothing)
SINTER_APPROACH = {"viscoelastic": "VISCOELASTIC_CONTACT", "none": "FRENKEL"}
#: divisors of the case's Δt tried for a mercurydpm_stable case, in order
DIVISORS = (1, 2, 5, 10, 20, 50, 100)
#: uniform rows added to the measured times' rows of a laser export (for plots of the driver's curve)
UNIFORM_ROWS = 200

#: per-run columns of the parameter file: (MercuryDPM name, unit, layout column, meaning)
RUN_COLUMNS = (
    ("loadingStiffness", "N/m", L.K1, "k1 at the chamber temperature before softening"),
    ("unloadingStiffnessMax", "N/m", L.K2MAX, "k2max"),
    ("cohesionStiffness", "N/m", L.KC, "kc"),
    ("penetrationDepthMax", "1", L.PHI_F, "phi_f"),
    ("dissipation", "kg/s", L.DAMPING, "gamma_n from the restitution and the particle mass"),
    ("sinterAdhesion", "N/m", L.SINTER_ADHESION, "f_s = sinter_adhesion_ratio * k1"),
    ("complianceZero", "1/Pa", L.COMPLIANCE, "C0"),
    ("surfTension", "N/m", L.SURFACE_TENSION, "gamma"),
    ("fluidity", "1/(Pa s)", L.FLUIDITY, "C1"),
    ("separationDis", "m", L.SEPARATION, "delta_c (a length)"),
    ("initialOverlap", "m", L.OVERLAP0, "delta_0 = R0 x0^2"),
    ("initialPlasticOverlap", "m", L.PLASTIC0, "delta_p(0) (the relaxed initial neck, or 0 at rest)"),
    ("convection", "W/(m^2 K)", L.CONVECTION, "h"),
    ("emissivity", "1", L.EMISSIVITY, "epsilon"),
    ("laserGain", "1", L.LASER_GAIN, "G: absorbed power G (E_in/t_L) e_i"),
    ("pulseStart", "s", L.PULSE_START, "start of the pulse"),
)
#: scalars shared by every run: (name, unit, layout column, meaning)
SHARED_COLUMNS = (
    ("radius", "m", L.RADIUS, "R0 at the chamber temperature"),
    ("mass", "kg", L.MASS, "particle mass (conserved)"),
    ("heatCapacity", "J/(kg K)", L.HEAT_CAPACITY, "c_p"),
    ("thermalConductivity", "W/(m K)", L.CONDUCTIVITY, "k_cond (neck conduction)"),
    ("thermalExpansion", "1/K", L.EXPANSION, "alpha_T"),
    ("chamberTemperature", "K", L.T_INITIAL, "initial, fluid and radiative environment temperature"),
    ("meltingTemperature", "K", L.T_MELT, "T_melt of k1(T)"),
    ("softeningRange", "K", L.T_VAR, "T_var of k1(T); 0: no softening"),
    ("laserEnergy", "J", L.LASER_ENERGY, "E_in"),
    ("pulseDuration", "s", L.PULSE_DURATION, "t_L"),
    ("heat", "1", L.HEAT, "1: heat balance, expansion and softening; 0: isothermal"),
)


class ExportRefused(SintercalError):
    """The case cannot be exported to MercuryDPM (the message says why)."""


def exportable_law(case: Case) -> str:
    """The case's contact law if MercuryDPM can run it, else :class:`ExportRefused` naming it."""
    law = case.contact.law
    where = f"{case.source_file or case.name}: contact.law {law!r}"
    if law == "kinetic":
        raise ExportRefused(f"{where} is not a DEM contact law: it integrates the neck radius from a "
                            "viscosity eta(T) (docs/engine.md, kinetic pair model) with no force, stiffness "
                            "or overlap, so it implies no MercuryDPM SinterLin species; nothing exported "
                            "(export a mercurydpm_stable case of the same experiment instead)")
    if law == "paper":
        raise ExportRefused(f"{where}: MercuryDPM's kernel has no such sinter rate (its SinterLin rate is our "
                            "'mercurydpm' law); nothing exported")
    if law not in (EXPLICIT_LAW, STABLE_LAW):
        raise ExportRefused(f"{where}: unknown to the export")
    return law


def measured_times(experiment: Experiment) -> dict:
    """The measured times [s] of each observable of an experiment (``neck_ratio``, ``temperature``)."""
    return {name: np.asarray(t, dtype=float) for name, (t, _) in experiment.data.items()}


def all_times(times: dict) -> np.ndarray:
    """Every measured time of :func:`measured_times`, sorted and unique."""
    return np.unique(np.concatenate(list(times.values())))


def bracket_steps(times: np.ndarray, dt: float, n_steps: int, uniform: int = 0) -> np.ndarray:
    """Completed-step counts just below and above every time (and ``uniform`` rows from 0 to the end)."""
    s = np.asarray(times, dtype=float) / dt
    steps = np.r_[0, np.clip(np.floor(s), 0, n_steps), np.clip(np.ceil(s), 0, n_steps)]
    if uniform:
        steps = np.r_[steps, np.rint(np.linspace(0.0, n_steps, uniform))]
    return np.unique(steps.astype(np.int64))


def with_time_step(scene: PairScene, dt: float, out_steps: np.ndarray | None = None) -> PairScene:
    """The scene at time step ``dt`` [s] (MercuryDPM's loop count to the scene's end) and output steps."""
    n_steps = step_count(scene.end_time_s, dt)
    if out_steps is None:
        out_steps = np.unique(np.clip(np.rint(scene.times_s / dt), 0, n_steps).astype(np.int64))
    return replace(scene, dt=float(dt), n_steps=n_steps, out_steps=np.asarray(out_steps, dtype=np.int64))


@dataclass
class TimeStepCheck:
    """Outcome of :func:`check_time_step`: the Δt exported and what it was checked against.

    ``tried`` holds ``(dt [s], steps, max |Δ a/R|, max |Δ T| [K])`` of every step size run, in order;
    errors are taken at the measured times, against the calibrated curve (the case's own law and
    fidelity), both particles' temperatures.
    """

    dt: float
    n_steps: int
    divisor: int
    neck_tolerance: float
    temperature_tolerance_K: float
    max_neck_error: float
    max_temperature_error_K: float
    checked: bool
    tried: list = field(default_factory=list)


def _deviations(res, ref, times: dict) -> tuple[float, float]:
    """Largest |Δ a/R| at the neck's measured times and |Δ T| [K] (both particles) at the temperature's."""
    e_neck = e_temp = 0.0
    for name, t in times.items():
        if name == "neck_ratio":
            e_neck = float(np.max(np.abs(np.interp(t, res.times_s, res.neck_ratio[0])
                                         - np.interp(t, ref.times_s, ref.neck_ratio[0]))))
        elif name == "temperature":
            e_temp = max(float(np.max(np.abs(np.interp(t, res.times_s, res.temperature_K[0, k])
                                             - np.interp(t, ref.times_s, ref.temperature_K[0, k]))))
                         for k in range(2))
    return e_neck, e_temp


@contextmanager
def _explicit_on_purpose():
    """Silence the engine's warning that the explicit law is stiff: here it is run to measure that."""
    engine_log = logging.getLogger("sintercal.engine.simulate")
    level = engine_log.level
    engine_log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        engine_log.setLevel(level)


def check_time_step(scene: PairScene, values: dict, times: dict, *, neck_tolerance: float = 5e-4,
                    temperature_tolerance_K: float = 0.05, max_steps: float = 2e7,
                    divisors=DIVISORS) -> TimeStepCheck:
    """Choose the Δt at which MercuryDPM's explicit update reproduces the calibrated curve.

    The calibrated curve is the scene's own law and fidelity at ``values``; the explicit ``mercurydpm``
    law runs at Δt = scene.dt / d for each divisor d in turn (while its step count stays within
    ``max_steps``) until its a/R and both temperatures at ``times`` are within the tolerances.

    Parameters
    ----------
    scene : PairScene
        The calibrated scene (its law ``mercurydpm_stable``; a ``mercurydpm`` scene is returned at its
        own Δt, unchecked: it is the law MercuryDPM runs).
    values : dict
        Model-parameter values of one run (scalars, SI).
    times : dict
        Observable -> times [s] to compare at (:func:`measured_times`): a/R at ``neck_ratio``'s,
        both temperatures at ``temperature``'s.
    neck_tolerance, temperature_tolerance_K : float
        Largest |Δ a/R| [-] and |Δ T| [K] accepted.
    max_steps : float
        Step budget of one run.

    Raises
    ------
    ExportRefused
        If no divisor within the budget gets there, naming every Δt tried and its errors.
    """
    if scene.law == EXPLICIT_LAW:
        return TimeStepCheck(scene.dt, scene.n_steps, 1, neck_tolerance, temperature_tolerance_K, 0.0, 0.0,
                             checked=False)
    if scene.law != STABLE_LAW:
        raise ExportRefused(f"case {scene.case_name!r}: law {scene.law!r} has no explicit counterpart")
    every = all_times(times)
    ref = simulate(scene, values, n=1)
    if ref.status[0]:
        raise ExportRefused(f"case {scene.case_name!r}: the calibrated curve itself failed "
                            f"({L.STATUS_NAMES[int(ref.status[0])]}); nothing to reproduce")
    tried = []
    for d in divisors:
        dt = scene.dt / d
        n_steps = step_count(scene.end_time_s, dt)
        if n_steps > max_steps:
            break
        trial = with_time_step(scene, dt, bracket_steps(every, dt, n_steps))
        with _explicit_on_purpose():
            res = simulate(trial, values, n=1, law=EXPLICIT_LAW, fidelity="dynamic")
        if res.status[0]:
            tried.append((dt, n_steps, math.inf, math.inf))
            continue
        e_neck, e_temp = _deviations(res, ref, times)
        tried.append((dt, n_steps, e_neck, e_temp))
        if e_neck <= neck_tolerance and e_temp <= temperature_tolerance_K:
            return TimeStepCheck(dt, n_steps, d, neck_tolerance, temperature_tolerance_K, e_neck, e_temp,
                                 checked=True, tried=tried)
    report = "; ".join(f"dt = {dt:.4g} s ({n} steps): |d a/R| {en:.3g}, |d T| {et:.3g} K"
                       for dt, n, en, et in tried) or "none (even the case's own dt exceeds the budget)"
    raise ExportRefused(
        f"case {scene.case_name!r}: MercuryDPM's explicit delta_p update does not reproduce the calibrated "
        f"{STABLE_LAW} curve within |d a/R| <= {neck_tolerance:g} and |d T| <= {temperature_tolerance_K:g} K "
        f"at any time step within the budget of {max_steps:.3g} steps; tried {report}")


def driver_runs(scene: PairScene, values: dict, n: int) -> tuple[dict, np.ndarray]:
    """The shared scalars and the per-run table (rows: runs; columns :data:`RUN_COLUMNS`) that the
    driver reads, from the engine's own parameter matrix of ``n`` runs of ``values``."""
    P = scene.matrix(values, n)
    if np.any(P[:, [c for _, _, c, _ in SHARED_COLUMNS]] != P[:1, [c for _, _, c, _ in SHARED_COLUMNS]]):
        raise SintercalError(f"case {scene.case_name!r}: a shared scene value differs between runs")
    shared = {name: float(P[0, col]) for name, _, col, _ in SHARED_COLUMNS}
    shared["density"] = float(scene.density)
    shared["sinterType"] = SINTER_APPROACH[scene.sinter_type]
    shared["sinterRate"] = 0.0  # MercuryDPM's FRENKEL rate: our laws have none (type none grows nothing)
    table = np.stack([P[:, col] for _, _, col, _ in RUN_COLUMNS], axis=1)
    return shared, table


def _fmt(x) -> str:
    return repr(float(x)) if not isinstance(x, str) else x


def write_parameter_file(path, *, case_name: str, experiment: str | None, scene: PairScene, shared: dict,
                         table: np.ndarray, labels: list[str], check: TimeStepCheck) -> Path:
    """Write the driver's parameter file (``key value...`` lines, ``#`` comments; SI units, kelvin).

    Numbers are written with Python's ``repr`` (shortest round-trip form, 17 significant digits at
    most), so reading them back gives the same doubles.
    """
    path = Path(path)
    units = {n: (u, m) for n, u, _, m in SHARED_COLUMNS}
    units.update(density=("kg/m^3", "density (mass = 4/3 pi R0^3 density)"),
                 sinterType=("-", "MercuryDPM SINTER_APPROACH"),
                 sinterRate=("1/s", "FRENKEL sinter rate (0: the FRENKEL type stands for no sintering)"))
    r0, dr, e1, e2 = scene.absorption
    lines = [f"# MercuryDPM parameter file of case {case_name}"
             + (f", experiment {experiment}" if experiment else "") + " (written by sintercal export)",
             "# SI units throughout, temperatures in kelvin; one run per row of 'run' (0: posterior median)",
             f"format {FORMAT}", f"case {case_name}", f"experiment {experiment or case_name}"]
    for key, value in shared.items():
        unit, meaning = units[key]
        lines.append(f"{key} {_fmt(value)}  # [{unit}] {meaning}")
    lines += [f"timeStep {_fmt(check.dt)}  # [s] checked: {check.checked}, divisor {check.divisor} of the case's dt",
              f"numberOfTimeSteps {check.n_steps}  # MercuryDPM's loop count to endTime",
              f"endTime {_fmt(scene.end_time_s)}  # [s]",
              f"absorptionStart {_fmt(r0)}  # [1] first r = delta/(R1+R2) of the absorbed-fraction table",
              f"absorptionStep {_fmt(dr)}  # [1] spacing of r",
              f"absorptionParticle1 {len(e1)} " + " ".join(_fmt(v) for v in e1),
              f"absorptionParticle2 {len(e2)} " + " ".join(_fmt(v) for v in e2),
              f"outputSteps {len(scene.out_steps)} " + " ".join(str(int(s)) for s in scene.out_steps)]
    lines.append("# per-run columns: " + ", ".join(f"{n} [{u}] {m}" for n, u, _, m in RUN_COLUMNS))
    lines.append(f"columns {len(RUN_COLUMNS)} " + " ".join(n for n, _, _, _ in RUN_COLUMNS))
    lines.append(f"runs {len(table)}")
    for i, (row, label) in enumerate(zip(table, labels)):
        lines.append(f"run {i} " + " ".join(_fmt(v) for v in row) + f"  # {label}")
    path.write_text("\n".join(lines) + "\n")
    return path


def read_parameter_file(path) -> dict:
    """Read a parameter file back: ``{"scalars": {key: float or str}, "arrays": {key: ndarray},
    "columns": [names], "runs": ndarray[runs, columns]}`` (what the drivers read, for tests and
    benchmarks)."""
    scalars, arrays, runs, columns = {}, {}, [], []
    for raw in Path(path).read_text().splitlines():
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        key, rest = tokens[0], tokens[1:]
        if key == "run":
            runs.append([float(v) for v in rest[1:]])
        elif key == "columns":
            columns = rest[1:]
        elif key in ("absorptionParticle1", "absorptionParticle2", "outputSteps"):
            arrays[key] = np.array([float(v) for v in rest[1:]])
        else:
            value = " ".join(rest)
            try:
                scalars[key] = float(value)
            except ValueError:
                scalars[key] = value
    return {"scalars": scalars, "arrays": arrays, "columns": columns, "runs": np.array(runs)}


def write_export(out_dir, *, case: Case, scenes: dict, values: dict, n_draws: int, labels: list[str],
                 checks: dict, driver_sources: dict, readme: str) -> list[Path]:
    """Write the export directory: driver sources, CMake entry, one parameter file per experiment and
    the README. ``values`` maps experiment -> model values (arrays of 1 + n_draws runs)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in driver_sources.items():
        written.append(out / name)
        written[-1].write_text(text)
    for exp, scene in scenes.items():
        shared, table = driver_runs(scene, values[exp], 1 + n_draws)
        stem = "parameters.txt" if len(scenes) == 1 else f"parameters_{exp}.txt"
        written.append(write_parameter_file(out / stem, case_name=case.name, experiment=exp, scene=scene,
                                            shared=shared, table=table, labels=labels, check=checks[exp]))
    (out / "README.md").write_text(readme)
    written.append(out / "README.md")
    return written
