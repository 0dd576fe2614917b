"""Load a case file: schema validation plus the cross-field checks a schema cannot express."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from ..centring import derived_bounds
from ..errors import ConfigError
from .case_types import Case, Experiment, FrozenMap, Parameter, thaw
from .experiments import COLUMNS, check_plausible, read_series
from .loader import is_path, load_material, load_yaml, validate
from .parameters import MODEL_PARAMETERS


def _check_parameters(doc: dict, file: str) -> None:
    seen = set()
    experiment_names = {e["name"] for e in doc["experiments"]}
    for i, par in enumerate(doc["parameters"]):
        key = f"parameters.{i}"
        name = par["name"]
        par.setdefault("scale", "log")  # the schema's default (not filled in inside lists)
        model = par.setdefault("model", name)
        if model not in MODEL_PARAMETERS:
            raise ConfigError(f"unknown model parameter; known: {', '.join(sorted(MODEL_PARAMETERS))}",
                              file=file, key=f"{key}.model" if "model" in par else f"{key}.name", value=model)
        if name in seen:
            raise ConfigError("parameter listed twice", file=file, key=f"{key}.name", value=name)
        seen.add(name)
        if model in doc["fixed"]:
            raise ConfigError("parameter is both fixed and calibrated", file=file, key=f"fixed.{model}")
        unit = MODEL_PARAMETERS[model].unit
        if par["unit"] != unit:
            raise ConfigError(f"unit must be {unit!r} (SI)", file=file, key=f"{key}.unit", value=par["unit"])
        lo, hi = par["lower"], par["upper"]
        for bound, v in (("lower", lo), ("upper", hi)):
            if not math.isfinite(v):
                raise ConfigError("must be a finite number (the box is sampled uniformly)", file=file,
                                  key=f"{key}.{bound}", value=v)
        if not lo < hi:
            raise ConfigError(f"needs lower < upper, got [{lo}, {hi}]", file=file, key=f"{key}.lower", value=lo)
        if par["scale"] == "log" and lo <= 0:
            raise ConfigError("log scale needs lower > 0", file=file, key=f"{key}.lower", value=lo)
        if MODEL_PARAMETERS[model].positive and lo < 0:
            raise ConfigError("must be non-negative", file=file, key=f"{key}.lower", value=lo)
        if "default" in par and not lo <= par["default"] <= hi:
            raise ConfigError(f"default outside [{lo}, {hi}]", file=file, key=f"{key}.default", value=par["default"])
        for exp in par.get("experiments", []):
            if exp not in experiment_names:
                raise ConfigError(f"unknown experiment; known: {sorted(experiment_names)}", file=file,
                                  key=f"{key}.experiments", value=exp)


def _check_fixed(fixed: dict, file: str, prefix: str) -> None:
    for name, value in fixed.items():
        if not math.isfinite(value):
            raise ConfigError("must be finite", file=file, key=f"{prefix}.{name}", value=value)
        if MODEL_PARAMETERS[name].positive and value < 0:
            raise ConfigError("must be non-negative", file=file, key=f"{prefix}.{name}", value=value)
    if "restitution" in fixed and not 0.0 < fixed["restitution"] <= 1.0:
        raise ConfigError("restitution must lie in (0, 1]", file=file, key=f"{prefix}.restitution",
                          value=fixed["restitution"])
    for ratio in ("k2max_ratio",):
        if ratio in fixed and fixed[ratio] <= 1.0:
            raise ConfigError("must exceed 1 (k2max > k1)", file=file, key=f"{prefix}.{ratio}", value=fixed[ratio])


#: effect bound of a population in units of its largest spread (``population.effect_bound``
#: default): the truncation of N(0, tau^2) at 4 tau_max removes 6e-5 of its mass at most
EFFECT_BOUND_SPREADS = 4.0


def _expand_population(case: Case, file: str) -> Case:
    """The case with a population's spread and one effect per experiment added to its parameters.

    ``population.parameter`` names a shared calibrated parameter; each experiment gets the
    parameter ``<parameter>_effect_<experiment>`` (``role: effect``: experiment i's value is the
    shared value times exp(u_i), or plus u_i on the linear scale) and the case one
    ``<parameter>_spread`` (``role: spread``: tau, uniform on (0, spread.upper)). The resolved
    :class:`Population` has ``spread_name``, ``effects`` ({experiment: parameter name}),
    ``bound`` and ``model`` set, and with ``centred`` the ``derived`` effect (the last
    experiment's: minus the sum of the others, the shared value then the pairs' mean) and, with a
    covariate, the ``derived_trend`` one (:func:`_derive_centred`).
    """
    pop = case.population
    if pop is None:
        return case
    by_name = {p.name: (i, p) for i, p in enumerate(case.parameters)}
    name = pop.parameter
    if name not in by_name:
        raise ConfigError(f"not a calibrated parameter of the case; calibrated: {sorted(by_name)}",
                          file=file, key="population.parameter", value=name)
    i, par = by_name[name]
    if par.experiments:
        raise ConfigError("the pooled parameter must be shared by every experiment (no "
                          "parameters[].experiments): the effects are its per-experiment shifts",
                          file=file, key=f"parameters.{i}.experiments", value=list(par.experiments))
    scale = pop.scale
    if scale == "log" and par.lower <= 0:
        raise ConfigError("a log-scale effect multiplies a positive parameter", file=file,
                          key="population.scale", value=scale)
    experiments = [e.name for e in case.experiments]
    if len(experiments) < 2:
        raise ConfigError("a population needs at least two experiments to learn a spread from",
                          file=file, key="population", value=experiments)
    upper = float(pop.spread.upper)
    bound = float(EFFECT_BOUND_SPREADS * upper if pop.effect_bound is None else pop.effect_bound)
    if not bound > 2.0 * upper:
        raise ConfigError(f"must exceed twice spread.upper ({2.0 * upper}): a truncation inside "
                          "two spreads changes the population itself", file=file,
                          key="population.effect_bound", value=bound)
    unit = "-" if scale == "log" else par.unit
    spread = f"{name}_spread"
    effects = {e: f"{name}_effect_{e}" for e in experiments}
    clash = sorted({spread, *effects.values()} & set(by_name))
    if clash:
        raise ConfigError("a parameter has the name of a population parameter", file=file,
                          key="parameters", value=clash)
    added = [Parameter(name=spread, model=None, role="spread", unit=unit, lower=0.0, upper=upper,
                       scale="linear")]
    added += [Parameter(name=effect, model=None, role="effect", unit=unit, lower=-bound, upper=bound,
                        scale="linear", experiments=(exp,)) for exp, effect in effects.items()]
    resolved = replace(pop, spread_name=spread, effects=FrozenMap(effects), bound=bound, model=par.model,
                       centred=True if pop.centred else None)  # false: as if not given
    case = replace(case, parameters=(*case.parameters, *added), population=resolved)
    case = _add_covariate(case, name, unit, file) if pop.covariate else case
    return _derive_centred(case, file) if pop.centred else case


def _derive_centred(case: Case, file: str) -> Case:
    """Centred effects: the last effect derived (minus the sum of the others), and with a trend
    the second-last too (the effects then also orthogonal to the covariate); each derived
    effect's box widened to what the free ones reach (:func:`sintercal.centring.derived_bounds`)."""
    pop = case.population
    effects = list(pop.effects.values())
    x = [pop.covariate_values[e] for e in pop.effects] if pop.covariate else None
    try:
        reach = derived_bounds(pop.bound, len(effects), x)
    except ConfigError as exc:
        raise ConfigError(exc.message, file=file, key=exc.key, value=exc.value) from None
    derived = effects[-len(reach):]
    widened = dict(zip(derived, (float(r) for r in reach)))
    parameters = tuple(replace(p, lower=-widened[p.name], upper=widened[p.name]) if p.name in widened else p
                       for p in case.parameters)
    resolved = replace(pop, derived=derived[-1], derived_trend=derived[0] if len(derived) == 2 else None)
    return replace(case, parameters=parameters, population=resolved)


def covariate_value(case: Case, experiment: Experiment) -> float:
    """An experiment's relative covariate x = (c - c_ref)/c_ref in a case whose population has a
    trend (calibrated, held-out or predicted pairs alike)."""
    pop = case.population
    if experiment.name in pop.covariate_values:
        return pop.covariate_values[experiment.name]
    reference = pop.covariate_reference
    return (_covariate_of(case, experiment, pop.covariate.name) - reference) / reference


def covariate_extrapolated(case: Case, experiment: Experiment) -> bool:
    """Whether a pair predicted from a population with a trend lies outside the covariate range of
    the pairs that calibrated it (the trend, linear in the relative covariate, is then carried
    beyond its data: the band assumes it holds there). False for a case without a trend."""
    pop = case.population
    if pop is None or not pop.slope_name:
        return False
    calibrated = [covariate_value(case, e) for e in case.experiments]
    x = covariate_value(case, experiment)
    return bool(x < min(calibrated) or x > max(calibrated))


def _covariate_of(case: Case, experiment: Experiment, name: str) -> float:
    """An experiment's laser energy [J] or particle radius [m] (its own scene, else the case's)."""
    if name == "laser_energy_J":
        return experiment_laser_energy_J(case, experiment)
    return experiment_radius_m(case, experiment)


def experiment_laser_energy_J(case: Case, experiment: Experiment | None) -> float:
    """The irradiated laser energy E_in [J] of one experiment of a case (calibrated, held out or
    to predict; None: the case's own scene): its own ``scene.laser_energy_J``, else the case's
    ``scene.laser.energy_J``; 0 without a laser."""
    own = experiment.scene.laser_energy_J if experiment is not None else None
    if own is not None:
        return float(own)
    laser = case.scene.laser
    return float(laser.energy_J) if laser is not None else 0.0


def experiment_radius_m(case: Case, experiment: Experiment | None) -> float:
    """The particle radius [m] of one experiment of a case (None: the case's own scene): its own
    ``scene.radius_m``, else the case's ``scene.radius_m``, else the material's."""
    for radius in (experiment.scene.radius_m if experiment is not None else None, case.scene.radius_m):
        if radius is not None:
            return float(radius)
    return float(case.material["radius_m"])


def _add_covariate(case: Case, name: str, unit: str, file: str) -> Case:
    """A population's trend with an experiment property: the slope parameter
    ``<parameter>_slope`` and each pair's relative covariate x_i (calibrated, held-out and
    predicted pairs alike) in ``population.covariate_values``."""
    pop = case.population
    covariate = pop.covariate.name
    calibrated = {e.name: _covariate_of(case, e, covariate) for e in case.experiments}
    reference = sum(calibrated.values()) / len(calibrated)
    if reference <= 0 or max(calibrated.values()) == min(calibrated.values()):
        raise ConfigError(f"the experiments' {covariate} does not vary ({sorted(set(calibrated.values()))}): "
                          "a trend needs different values", file=file, key="population.covariate.name",
                          value=covariate)
    others = [case.holdout_experiment] if case.holdout_experiment else []
    values = {**calibrated, **{e.name: _covariate_of(case, e, covariate) for e in others}}
    # the pairs to predict are left out: they change no calibration (nor its store key);
    # covariate_value gives theirs from the reference
    slope = f"{name}_slope"
    bound = float(pop.covariate.slope_bound)
    resolved = replace(pop, covariate_reference=reference, slope_name=slope,
                       covariate_values=FrozenMap({n: (v - reference) / reference for n, v in values.items()}))
    return replace(case, population=resolved, parameters=(
        *case.parameters, Parameter(name=slope, model=None, role="slope", unit=unit, lower=-bound,
                                    upper=bound, scale="linear")))


def _check_series_keys(exp: dict, file: str, prefix: str) -> None:
    """A noise block or weight names one of the experiment's measured series: a misspelt
    observable would otherwise be ignored and its series keep the default noise or weight."""
    for block in ("noise", "weights"):
        for observable in exp.get(block) or {}:
            if observable not in exp["data"]:
                raise ConfigError(f"no measured series {observable!r} in this experiment; its series: "
                                  f"{', '.join(sorted(exp['data'])) or 'none'}",
                                  file=file, key=f"{prefix}.{block}.{observable}")


def _check_scene_overrides(case: Case, file: str) -> None:
    """A per-experiment radius needs an absorption that does not depend on it; a predicted pair
    has a name of its own and valid fixed values."""
    pairs = [(f"experiments.{i}", e) for i, e in enumerate(case.experiments)]
    if case.holdout_experiment:
        pairs.append(("holdout", case.holdout_experiment))
    pairs += [(f"predict.{i}", e) for i, e in enumerate(case.predict)]
    for key, exp in pairs:
        if exp.scene.radius_m is not None and uses_traced_absorption(case):
            raise ConfigError("the ray-traced absorption is tabulated for one radius (the case's); "
                              "give each radius its own case", file=file,
                              key=f"{key}.scene.radius_m", value=exp.scene.radius_m)
    measured = {e.name for key, e in pairs if not key.startswith("predict")}
    seen = set()
    for i, entry in enumerate(case.predict):
        if entry.name in measured or entry.name in seen:
            raise ConfigError("a predicted pair needs a name of its own (not an experiment's, not "
                              "twice)", file=file, key=f"predict.{i}.name", value=entry.name)
        seen.add(entry.name)
        unknown = sorted(set(entry.fixed) - set(MODEL_PARAMETERS))
        if unknown:
            raise ConfigError(f"unknown model parameter; known: {', '.join(sorted(MODEL_PARAMETERS))}",
                              file=file, key=f"predict.{i}.fixed.{unknown[0]}")
        _check_fixed(entry.fixed, file, f"predict.{i}.fixed")
        for j, par in enumerate(case.parameters):
            if par.experiments and not par.role:
                raise ConfigError("a pair never measured can be predicted from shared parameters only; "
                                  "this one belongs to some experiments", file=file,
                                  key=f"parameters.{j}.experiments", value=list(par.experiments))


def traced_material(case: Case) -> dict:
    """The material as the ray tracer must see it: the case's scene overrides applied.

    ``scene.radius_m`` replaces the particle radius and ``scene.laser.spot_radius_m`` /
    ``scene.laser.beam_angle_from_normal_deg`` the material's beam radius [m] and angle [deg], so a
    beam set in a case reaches :meth:`sintercal.optics.DoubletOptics.from_material`.

    Returns
    -------
    dict
        A plain copy of ``case.material`` (its ``laser`` block copied too).
    """
    material = thaw(case.material)
    material["laser"] = dict(material.get("laser", {}))
    scene = case.scene
    if scene.radius_m is not None:
        material["radius_m"] = float(scene.radius_m)
    for key in ("spot_radius_m", "beam_angle_from_normal_deg"):
        value = getattr(scene.laser, key) if scene.laser is not None else None
        if value is not None:
            material["laser"][key] = float(value)
    return material


def read_case_mapping(path: Path, _chain: tuple = ()) -> tuple[dict, list]:
    """A case file's mapping, merged over the case it ``extends`` (its top-level keys replace the
    base's; the base's relative data and material paths stay relative to the base file), and the
    case files read (this one first, then its bases).

    Raises
    ------
    ConfigError
        Naming the file and ``extends`` for a missing base file or a cycle.
    """
    raw = load_yaml(path)
    base_name = raw.get("extends")
    if base_name is None:
        return raw, [str(path)]
    file = str(path)
    if not isinstance(base_name, str) or not base_name.endswith((".yaml", ".yml")):
        raise ConfigError("must be the path of a case file (.yaml), relative to this one", file=file,
                          key="extends", value=base_name)
    base_path = path.parent / base_name
    chain = (*_chain, path.resolve())
    if base_path.resolve() in chain:
        raise ConfigError("cases extend each other in a cycle", file=file, key="extends", value=base_name)
    if not base_path.is_file():
        raise ConfigError(f"case file not found: {base_path}", file=file, key="extends", value=base_name)
    base, files = read_case_mapping(base_path, chain)
    for exp in base.get("experiments") or []:
        if not isinstance(exp, dict):
            continue
        for observable in COLUMNS:
            if isinstance(exp.get(observable), str):
                exp[observable] = str((base_path.parent / exp[observable]).resolve())
        for spec in (exp.get("series") or {}).values():
            if isinstance(spec, dict) and isinstance(spec.get("file"), str):
                spec["file"] = str((base_path.parent / spec["file"]).resolve())
    if isinstance(base.get("material"), str) and is_path(base["material"]):
        base["material"] = str((base_path.parent / base["material"]).resolve())
    base.pop("extends", None)
    return {**base, **{k: v for k, v in raw.items() if k != "extends"}}, [str(path), *files]


def _split_holdout(doc: dict, file: str) -> None:
    """Move the experiment named by ``holdout`` out of ``experiments`` into
    ``holdout_experiment``: calibrated on the others, predicted from their posterior."""
    name = doc.get("holdout")
    if name is None:
        doc["holdout_experiment"] = None
        return
    names = [e["name"] for e in doc["experiments"]]
    if name not in names:
        raise ConfigError(f"unknown experiment; known: {names}", file=file, key="holdout", value=name)
    if len(names) < 2:
        raise ConfigError("a hold-out needs at least one other experiment to calibrate on", file=file,
                          key="holdout", value=name)
    for i, par in enumerate(doc["parameters"]):
        if name in par.get("experiments", []):
            raise ConfigError("the held-out experiment has a parameter of its own, which no other "
                              "experiment can calibrate; a hold-out predicts from shared parameters only",
                              file=file, key=f"parameters.{i}.experiments", value=name)
    doc["holdout_experiment"] = doc["experiments"].pop(names.index(name))


def _read_experiment_series(exp: dict, index: int, path: Path, chamber_temperature_C: float) -> dict:
    """The measured series of experiment ``index``: observable -> (times [s], values as in the file).

    The shorthand keys (``neck_ratio``, ``temperature``: a CSV path, its column fixed) and
    ``series`` (observable -> file and column) are read alike; their paths become absolute in
    ``exp``. Which observables the case may use is its scene's choice, checked when the problem is
    built (:func:`sintercal.scenes.observable_of`).
    """
    file = str(path)
    given = {obs: (exp[obs], None) for obs in COLUMNS if obs in exp}
    for obs, spec in (exp.get("series") or {}).items():
        key = f"experiments.{index}.series.{obs}"
        if obs in given:
            raise ConfigError(f"the {obs} series is given twice, here and as experiments.{index}.{obs}; "
                              "keep one", file=file, key=key)
        given[obs] = (spec["file"], spec["column"])
    if not given:
        raise ConfigError("an experiment needs a measured series: neck_ratio (a CSV path) or series "
                          "(observable -> file and column)", file=file, key=f"experiments.{index}",
                          value=exp.get("name"))
    data = {}
    for obs, (name, column) in given.items():
        data_path = (path.parent / name).resolve()
        if column is None:
            exp[obs] = str(data_path)
        else:
            exp["series"][obs] = {"file": str(data_path), "column": column}
        times, values = read_series(data_path, obs, column)
        check_plausible(data_path, obs, times, values, chamber_temperature_C, column)
        data[obs] = (times, values)
    return data


def load_case(path: str | Path) -> Case:
    """Load, validate and resolve a case file.

    Returns
    -------
    Case
        The case with defaults filled in, ``material`` the loaded material, experiment data
        loaded (``experiments[i].data[observable] = (times_s, values)``), ``holdout_experiment``
        (the experiment named by ``holdout``, not among ``experiments``; None without one), a
        population expanded (:func:`_expand_population`) and ``source_file`` / ``source_dir`` /
        ``source_files`` (this file and the files it extends) set. A case that ``extends``
        another is that case with this file's top-level keys replacing its own.
    """
    path = Path(path)
    file = str(path)
    mapping, files = read_case_mapping(path)
    doc = validate(mapping, "case", file=file)  # the validated mapping; the Case is built below
    name = doc["material"]
    try:
        # next to the case, never in the installed package: `ps` is <case dir>/../materials/ps.yaml,
        # a path is relative to the case file
        doc["material"] = load_material(path.parent / name if is_path(name) else name,
                                        materials_dir=path.parent.parent / "materials")
    except ConfigError as exc:
        raise ConfigError(str(exc), file=file, key="material", value=name) from None
    _check_fixed(doc["fixed"], file, "fixed")
    for i, exp in enumerate(doc["experiments"]):
        _check_fixed(exp.get("fixed", {}), file, f"experiments.{i}.fixed")
        exp["data"] = _read_experiment_series(exp, i, path, doc["scene"]["chamber_temperature_C"])
        _check_series_keys(exp, file, f"experiments.{i}")
    _split_holdout(doc, file)
    _check_parameters(doc, file)
    if doc["name"] != path.stem:
        raise ConfigError("name must equal the file name without .yaml", file=file, key="name", value=doc["name"])
    doc.update(source_file=file, source_files=files, source_dir=str(path.parent.resolve()))
    typed = Case.from_mapping(doc, file)
    _check_scene_overrides(typed, file)
    return _expand_population(typed, file)


def has_laser(case: Case) -> bool:
    """Whether the case's scene has a laser pulse with non-zero energy (in any of its experiments)."""
    if case.scene.laser is None:
        return False
    return max(experiment_laser_energy_J(case, e) for e in (None, *case.experiments)) > 0


def uses_traced_absorption(case: Case) -> bool:
    """Whether the case's DEM takes its absorbed fractions from the ray-traced, fitted table.

    The one place this is decided: a laser pulse with energy > 0 and ``absorption.source:
    raytrace`` (the schema's default). Such a case needs the material's table
    (:func:`sintercal.io.absorption.absorption_table`); every other case uses its constants or
    no absorption at all.
    """
    return has_laser(case) and case.absorption.source == "raytrace"


def restrict_case(case: Case, calibrated, fidelity: str | None = None) -> Case:
    """The case calibrating only the parameters named in ``calibrated``; the others are fixed at
    the centres of their boxes (geometric centre for log-scale ones), and ``fidelity`` (if given)
    replaces ``integration.fidelity``. For reduced calibrations and benchmarks on cheap variants
    of a case. A population's own parameters left out are dropped: at their centres (no shift)
    they set no model parameter."""
    centres = {p.model: (math.sqrt(p.lower * p.upper) if p.scale == "log" else 0.5 * (p.lower + p.upper))
               for p in case.parameters if p.name not in calibrated and not p.role}
    out = replace(case.with_fixed(**centres),
                  parameters=tuple(p for p in case.parameters if p.name in calibrated))
    if fidelity is not None:
        out = replace(out, integration=replace(out.integration, fidelity=fidelity))
    return out
