"""From a validated case to what the kernels need: a per-sample parameter matrix, Δt, output steps.

A :class:`PairScene` holds one experiment's scene of a case (a joint case has one per experiment).
Its :meth:`PairScene.matrix` turns model-parameter values (scalars or arrays of N samples, SI) into
the parameter matrix of :mod:`.layout` for a contact law of :mod:`.laws`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config.case import experiment_laser_energy_J, experiment_radius_m, uses_traced_absorption
from ..config.case_types import Case, Experiment, Parameter
from ..config.parameters import MODEL_PARAMETERS
from ..errors import InputError
from . import layout as L
from .integrator import count_steps
from .laws import contact_law
from .viscosity import material_viscosity

KELVIN = 273.15


def damping_from_restitution(mass, k1, restitution):
    """γn = −√(2 m k1 / (π² + ln² e)) ln e [kg/s] (m: particle mass; reduced mass m/2)."""
    log_e = np.log(restitution)
    return -np.sqrt(2.0 * mass * k1 / (math.pi**2 + log_e**2)) * log_e


def collision_time(mass, k1, damping):
    """t_c = π / √(k1/(m/2) − (γn/m)²) [s], MercuryDPM's operation order."""
    return math.pi / np.sqrt(k1 / (mass / 2.0) - (damping / mass) ** 2)


@dataclass
class PairScene:
    """One simulated experiment: fixed values, time grid and absorption table.

    Attributes
    ----------
    base : dict
        Model-parameter values (SI) used when a call does not give them.
    dt : float
        Time step [s], the same for every sample of the case (so results never depend on batching).
    out_steps : ndarray of int64
        Completed-step counts at which the state is recorded; ``times_s = out_steps * dt``. In the
        ``experiment`` output mode: step 0, the steps just below and above every measured time, and
        ``integration.output.dense_times`` steps log-spaced from the first step to the end.
    """

    case_name: str
    experiment: str | None
    law: str
    heat: bool
    softening: bool
    sinter_type: str
    radius: float
    density: float
    mass: float
    material: dict
    chamber_temperature_K: float
    laser_energy_J: float
    pulse_duration_s: float
    end_time_s: float
    base: dict
    dt: float
    n_steps: int
    out_steps: np.ndarray
    absorption: tuple = field(default=(0.0, 1.0, np.zeros(2), np.zeros(2)))
    fidelity: str = "auto"
    quasistatic: dict = field(default_factory=lambda: {"rtol": 1e-5, "max_lag": 3e-4, "max_steps": 20000})
    initial_state: str = "equilibrium"
    neck_law: str = "pokluda"  # kinetic law only: pokluda | staged

    @property
    def times_s(self) -> np.ndarray:
        return self.out_steps * self.dt

    def values(self, overrides: dict | None = None, n: int | None = None) -> dict:
        """Model-parameter values as float arrays of length n (overrides broadcast over samples)."""
        overrides = dict(overrides or {})
        unknown = sorted(set(overrides) - set(MODEL_PARAMETERS))
        if unknown:
            raise InputError(f"unknown model parameter(s) {unknown}; known: {sorted(MODEL_PARAMETERS)}")
        sizes = {np.size(v) for v in overrides.values()} - {1}
        if len(sizes) > 1:
            raise InputError(f"parameter arrays of different lengths: {sorted(sizes)}")
        n = n or (sizes.pop() if sizes else 1)
        out = {}
        for name in MODEL_PARAMETERS:
            value = np.asarray(overrides.get(name, self.base[name]), dtype=float)
            out[name] = np.broadcast_to(value, (n,)).astype(float)
        return out

    def matrix(self, overrides: dict | None = None, n: int | None = None, law: str | None = None) -> np.ndarray:
        """The kernels' parameter matrix of contact law ``law`` (default: the scene's), validated.

        The one layout of :mod:`.layout`: the shared columns ``P[:, :N_PARAMS]`` for every law, then
        the law's own block (:class:`sintercal.engine.laws.ContactLaw`). Clear errors, never NaN.
        """
        record = contact_law(law or self.law)
        v = self.values(overrides, n)
        n = len(v["stiffness"])
        where = f"case {self.case_name!r}"
        for name, arr in v.items():
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{where}: parameter {name!r} has a non-finite value {float(arr[~np.isfinite(arr)][0])!r}")
        record.check(v, self)
        P = np.zeros((n, L.N_PARAMS + record.columns))
        k1 = v["stiffness"]
        P[:, L.RADIUS] = self.radius
        P[:, L.MASS] = self.mass
        P[:, L.OVERLAP0] = self.radius * v["initial_neck_ratio"] ** 2
        P[:, L.K1] = k1
        P[:, L.K2MAX] = v["k2max_ratio"] * k1
        P[:, L.KC] = v["kc_ratio"] * k1
        P[:, L.PHI_F] = v["plasticity_depth"]
        P[:, L.DAMPING] = damping_from_restitution(self.mass, k1, v["restitution"])
        P[:, L.SINTER_ADHESION] = v["sinter_adhesion_ratio"] * k1
        P[:, L.COMPLIANCE] = v["compliance"]
        P[:, L.SURFACE_TENSION] = v["surface_tension"]
        P[:, L.FLUIDITY] = v["fluidity"]
        P[:, L.SEPARATION] = v["separation_distance"]
        P[:, L.SINTER_TYPE] = {"none": L.SINTER_NONE, "viscoelastic": L.SINTER_VISCOELASTIC}[self.sinter_type]
        P[:, L.HEAT_CAPACITY] = self.material["heat_capacity_J_kgK"]
        P[:, L.CONDUCTIVITY] = self.material["thermal_conductivity_W_mK"]
        P[:, L.CONVECTION] = v["convection"]
        P[:, L.EMISSIVITY] = v["emissivity"]
        P[:, L.T_FLUID] = self.chamber_temperature_K
        P[:, L.T_ENV] = self.chamber_temperature_K
        P[:, L.T_INITIAL] = self.chamber_temperature_K
        P[:, L.EXPANSION] = self.material["thermal_expansion_1_K"]
        P[:, L.T_REF] = self.chamber_temperature_K
        P[:, L.T_MELT] = self.material["melting_temperature_K"]
        P[:, L.T_VAR] = self.material.get("softening_range_K", 10.0) if self.softening else 0.0
        P[:, L.LASER_ENERGY] = self.laser_energy_J
        P[:, L.PULSE_DURATION] = self.pulse_duration_s if self.pulse_duration_s > 0 else 1.0
        P[:, L.PULSE_START] = v["pulse_start"]
        P[:, L.LASER_GAIN] = v["laser_gain"]
        P[:, L.HEAT] = 1.0 if self.heat else 0.0
        record.pack(P, v, self)
        return P


def step_count(end_time_s: float, dt: float) -> int:
    """Steps of a run: MercuryDPM's accumulated-time loop count, so that n_steps * dt >= end_time_s."""
    n_steps = int(count_steps(end_time_s, dt))
    if n_steps * dt < end_time_s:  # the accumulated sum reached end_time_s, the product may fall short
        n_steps += 1
    return n_steps


def _max_over_box(case: Case, model_name: str, base_value: float) -> float:
    uppers = [p.upper for p in case.parameters if p.model == model_name]
    pop = case.population
    if pop and pop.model == model_name:  # an experiment's shift reaches beyond the shared box
        # a centred population's derived effects reach their own, wider boxes
        reach = max([pop.bound, *(abs(p.lower) for p in case.parameters
                                  if p.name in (pop.derived, pop.derived_trend))])
        if pop.slope_name:  # ... by its effect and by the trend's slope times its covariate
            slope = next(p for p in case.parameters if p.name == pop.slope_name)
            x_max = max([abs(x) for x in (pop.covariate_values or {}).values()], default=0.0)
            reach += max(abs(slope.lower), abs(slope.upper)) * x_max
        uppers = [u * math.exp(reach) if pop.scale == "log" else u + reach for u in uppers]
    return max([base_value, *uppers])


def _time_step(case: Case, mass: float, base: dict, pulse: float) -> float:
    integ = case.integration
    if integ.time_step_s is not None:
        return float(integ.time_step_s)
    # the stiffest sample of the box sets Δt, so every sample of a case shares one time grid
    k1 = _max_over_box(case, "stiffness", base["stiffness"])
    e_min = min([base["restitution"], *[p.lower for p in case.parameters if p.model == "restitution"]])
    t_c = collision_time(mass, k1, damping_from_restitution(mass, k1, e_min))
    dt = t_c / integ.steps_per_collision
    if pulse > 0:
        dt = min(dt, pulse / integ.steps_per_pulse)
    return float(min(dt, integ.max_time_step_s))


def _output_steps(case: Case, experiment: Experiment | None, dt: float, n_steps: int) -> np.ndarray:
    out = case.integration.output
    if out.mode == "mercurydpm_rows":
        save = int(case.scene.end_time_s / dt / out.rows)
        steps = np.r_[np.arange(0, n_steps, save), n_steps]
    elif out.mode == "uniform" or experiment is None or not experiment.data:
        steps = np.rint(np.linspace(0.0, n_steps, out.n_times))
    else:
        # the steps just below and above every measured time: linear interpolation onto the data's
        # own times is then O(dt^2) and never extrapolates (n_steps * dt >= end_time_s)
        times = np.concatenate([t for t, _ in experiment.data.values()]) / dt
        steps = np.r_[0, np.clip(np.floor(times), 0, n_steps), np.clip(np.ceil(times), 0, n_steps)]
        # and a grid log-spaced from the first step to the end, on which the model is drawn (between
        # sparse data times a straight line would hide the pulse); it adds no point between a
        # measured time's two neighbours, so the likelihood's interpolation is unchanged
        if out.dense_times > 0 and n_steps > 1:
            steps = np.r_[steps, np.rint(np.geomspace(1.0, n_steps, out.dense_times))]
    return np.unique(steps.astype(np.int64))


def build_scene(case: Case, experiment: str | None = None, absorption: tuple | None = None) -> PairScene:
    """Build the scene of one experiment of a loaded case (see :func:`sintercal.config.load_case`).

    Parameters
    ----------
    case : Case
        A case from :func:`sintercal.config.load_case`.
    experiment : str, optional
        Experiment name (joint cases); default: the first (or none).
    absorption : tuple, optional
        ``(r0, dr, e1, e2)``: absorbed fractions of particles 1 and 2 on the uniform grid
        r = r0 + k dr of r = δ/(2R) (e.g. from ``AbsorptionFit.tabulate``). Required when the case
        uses the traced table (:func:`sintercal.config.uses_traced_absorption`; nothing is traced
        here); otherwise the default is the case's ``absorption`` constants, or zero without laser.
    """
    material = case.material
    scene_cfg = case.scene
    exps = case.experiments
    exp = None
    if exps:
        matches = [e for e in exps if experiment in (None, e.name)]
        if not matches:
            raise InputError(f"case {case.name!r} has no experiment {experiment!r}; "
                             f"known: {[e.name for e in exps]}")
        exp = matches[0]
    radius = experiment_radius_m(case, exp)
    density = float(material["density_kg_m3"] if scene_cfg.density_kg_m3 is None else scene_cfg.density_kg_m3)
    mass = 4.0 / 3.0 * math.pi * radius**3 * density
    base = {}
    for name, spec in MODEL_PARAMETERS.items():
        base[name] = spec.default
    base["surface_tension"] = material["surface_tension_N_m"]
    base["separation_distance"] = 0.25 * radius
    base["compliance"] = (1.0 - material["poisson_ratio"] ** 2) / material["youngs_modulus_Pa"]
    base.update(material_viscosity(material))  # kinetic law: eta(T) of the material
    base.update(case.fixed)
    if exp is not None:
        base.update(exp.fixed)
    for par in case.parameters:
        if par.role:
            continue  # a population's spread and effects are no model parameters
        if exp is None or not par.experiments or exp.name in par.experiments:
            base[par.model] = _box_centre(par) if par.default is None else par.default
    laser = scene_cfg.laser
    energy = experiment_laser_energy_J(case, exp)
    pulse = float(laser.pulse_duration_s) if laser else 0.0
    dt = _time_step(case, mass, base, pulse)
    end = float(scene_cfg.end_time_s)
    n_steps = step_count(end, dt)
    if absorption is None:
        src = case.absorption
        if uses_traced_absorption(case):
            raise InputError(f"{case.source_file}: the case uses the ray-traced absorption (absorption.source: "
                             f"raytrace); pass its table as absorption= "
                             f"(sintercal.io.absorption.absorption_table traces it once and caches it)")
        if laser is None or energy == 0.0:
            absorption = (0.0, 1.0, np.zeros(2), np.zeros(2))
        else:
            if src.particle1 is None or src.particle2 is None:
                raise InputError(f"{case.source_file}: absorption.source 'constant' needs particle1 and particle2")
            absorption = (0.0, 1.0, np.full(2, float(src.particle1)), np.full(2, float(src.particle2)))
    return PairScene(
        case_name=case.name, experiment=exp.name if exp else None, law=case.contact.law,
        heat=bool(scene_cfg.heat), softening=bool(case.contact.softening),
        sinter_type=case.contact.sinter_type, radius=radius, density=density, mass=mass,
        material=material, chamber_temperature_K=float(scene_cfg.chamber_temperature_C) + KELVIN,
        laser_energy_J=energy, pulse_duration_s=pulse, end_time_s=end, base=base, dt=dt, n_steps=n_steps,
        out_steps=_output_steps(case, exp, dt, n_steps), absorption=absorption,
        fidelity=case.integration.fidelity, quasistatic=case.integration.quasistatic.to_mapping(),
        initial_state=scene_cfg.initial_state, neck_law=case.contact.neck_law,
    )


def _box_centre(par: Parameter) -> float:
    lo, hi = par.lower, par.upper
    return math.sqrt(lo * hi) if par.scale == "log" else 0.5 * (lo + hi)


def model_values(case: Case, values: dict, experiment: str | None = None) -> dict:
    """Map a case's calibratable-parameter values (by case name) to model-parameter values.

    Parameters applying only to other experiments of a joint case are dropped. In a case with a
    ``population``, the experiment's effect (if given) shifts the pooled parameter: times exp(u)
    on the log scale, plus u on the linear one; the spread is no model parameter.

    Raises
    ------
    InputError
        For a name that is not one of the case's calibratable parameters.
    """
    by_name = {p.name: p for p in case.parameters}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        raise InputError(f"{case.source_file or case.name}: unknown parameter(s) {unknown}; "
                         f"this case calibrates {sorted(by_name)}")
    out = {}
    for name, value in values.items():
        par = by_name[name]
        if par.role:
            continue  # a population's spread and effects are no model parameters (below)
        if experiment is None or not par.experiments or experiment in par.experiments:
            out[par.model] = value
    pop = case.population
    if pop and experiment and pop.model in out:
        # the experiment's pair: the shared value times exp(shift) (log scale) or plus the shift,
        # shift = its effect u plus the population's trend slope x (where the case has one)
        shift = 0.0
        effect, slope = pop.effects.get(experiment), pop.slope_name
        if effect in values:
            shift = shift + np.asarray(values[effect], dtype=float)
        if slope in values and experiment in (pop.covariate_values or {}):
            shift = shift + np.asarray(values[slope], dtype=float) * pop.covariate_values[experiment]
        if np.any(shift != 0.0):
            shared = out[pop.model]
            out[pop.model] = shared * np.exp(shift) if pop.scale == "log" else shared + shift
    return out
