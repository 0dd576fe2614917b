"""The loaded case as typed, immutable data (frozen dataclasses; read-only mappings inside).

A :class:`Case` is built in one place, :meth:`Case.from_mapping`, from the resolved mapping that
:func:`sintercal.config.load_case` makes of a case file (schema defaults filled in, the material
and the measured series loaded, the hold-out split off, a population expanded) or that a test or
scene makes in memory. Field names are the case schema's keys
(``src/sintercal/schemas/case.schema.json``), values SI except the ``*_C`` temperatures (degC).
A derived case (a hold-out, a pair to predict, a restricted calibration) is
``dataclasses.replace(case, ...)``; the original is never edited. :meth:`Case.to_mapping` gives
the mapping back, key for key: the store key (:func:`sintercal.pipeline.physics_metadata`)
hashes it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from . import loader


class FrozenMap(Mapping):
    """A read-only mapping (nested mappings and lists frozen too: :func:`freeze`)."""

    __slots__ = ("_data",)

    def __init__(self, data=()):
        object.__setattr__(self, "_data", {k: freeze(v) for k, v in dict(data).items()})

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __setattr__(self, name, value):
        raise AttributeError("a FrozenMap is read-only")

    def __eq__(self, other):
        return isinstance(other, Mapping) and _equal(self._data, dict(other))

    def __hash__(self):  # equal mappings have equal keys (values may be arrays)
        return hash(tuple(self._data))

    def __repr__(self):
        return f"FrozenMap({self._data!r})"


EMPTY = FrozenMap()


def _equal(a, b) -> bool:
    """Equality of plain data that may hold arrays (equal shapes and values)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    return a == b


def freeze(value):
    """``value`` read-only: mappings as :class:`FrozenMap`, lists as tuples, arrays not writeable."""
    if isinstance(value, FrozenMap):
        return value
    if isinstance(value, Mapping):
        return FrozenMap(value)
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    if isinstance(value, np.ndarray):
        value = value.view()
        value.flags.writeable = False
    return value


def thaw(value):
    """The plain-data copy of a frozen value: dicts and lists (arrays as they are; a section as
    its ``to_mapping()``)."""
    if hasattr(value, "to_mapping"):
        return value.to_mapping()
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple) and not _is_series(value):
        return [thaw(v) for v in value]
    return value


def _is_series(value) -> bool:
    """A measured series ``(times_s, values)`` stays a tuple of arrays."""
    return len(value) == 2 and all(isinstance(v, np.ndarray) for v in value)


# ------------------------------------------------------------------------- building, checking

#: a scalar field's annotation -> (accepted types, what the message asks for)
_SCALARS = {"float": ((int, float, np.floating, np.integer), "a number"), "int": ((int, np.integer), "an integer"),
            "bool": ((bool,), "true or false"), "str": ((str,), "a string")}


def _expected(annotation: str, value) -> str | None:
    """What a scalar field with this annotation needs if ``value`` does not fit it, else None
    (other fields are checked by their section, or are plain data)."""
    kind = annotation.split("|")[0].strip()
    if kind not in _SCALARS or (value is None and "None" in annotation):
        return None
    types, wanted = _SCALARS[kind]
    ok = isinstance(value, types) and not (kind in ("float", "int") and isinstance(value, bool))
    return None if ok else wanted


def _build(cls, mapping, key: str, file, **built):
    """An instance of the section ``cls`` from ``mapping`` (at ``key`` of the case), the nested
    sections given in ``built``; a missing, unknown or ill-typed key is a ConfigError naming it."""
    if not isinstance(mapping, Mapping):
        raise ConfigError("must be a mapping", file=file, key=key or None, value=mapping)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and not f.name.startswith("given")}
    where = f"{key}." if key else ""
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r}; allowed keys here: {', '.join(sorted(fields))}",
                          file=file, key=f"{where}{unknown[0]}")
    values = {}
    for name, f in fields.items():
        if name in built:
            values[name] = built[name]
        elif name in mapping:
            value = mapping[name]
            wanted = _expected(str(f.type), value)
            if wanted:
                raise ConfigError(f"must be {wanted}", file=file, key=f"{where}{name}", value=value)
            values[name] = freeze(value)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError("missing key", file=file, key=f"{where}{name}")
    return cls(**values)


def _emit(section, always=()) -> dict:
    """A section as the mapping it came from: its set fields (None ones left out, but those of
    ``always``), nested sections and frozen data thawed."""
    out = {}
    for f in dataclasses.fields(section):
        if f.name.startswith("given"):
            continue
        value = getattr(section, f.name)
        if value is None and f.name not in always:
            continue
        out[f.name] = thaw(value)
    return out


# ----------------------------------------------------------------------------------- sections

class _Frozen:
    """Fields frozen on construction (``dataclasses.replace`` included): a mapping or list given
    becomes read-only (:func:`freeze`)."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            frozen = freeze(value)
            if frozen is not value:
                object.__setattr__(self, f.name, frozen)


@dataclass(frozen=True)
class Laser(_Frozen):
    """The laser pulse of a scene (``scene.laser``)."""

    energy_J: float  #: irradiated energy E_in [J]
    pulse_duration_s: float  #: pulse duration t_L [s]
    spot_radius_m: float | None = None  #: beam radius R_L [m]; None: the material's
    beam_angle_from_normal_deg: float | None = None  #: [deg]; None: the material's

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Scene(_Frozen):
    """The simulated scene (``scene``): a particle pair unless ``kind`` names another scene."""

    chamber_temperature_C: float  #: chamber (and initial pair) temperature [degC]
    end_time_s: float  #: simulated time [s]
    heat: bool  #: whether the pair's temperature is integrated
    initial_state: str  #: ``equilibrium`` or ``rest``
    kind: str | None = None  #: a registered scene kind (:mod:`sintercal.scenes`); None: the pair's
    radius_m: float | None = None  #: particle radius [m]; None: the material's
    density_kg_m3: float | None = None  #: [kg/m^3]; None: the material's
    initial_neck_note: str | None = None  #: provenance of the initial neck (not hashed)
    laser: Laser | None = None  #: the pulse; None: no laser
    #: settings of a registered scene kind beyond the pair's (a case file's scene block has none:
    #: the schema closes it; a scene built in memory may set them with a ``kind``)
    extra: Mapping[str, Any] = EMPTY

    def to_mapping(self) -> dict:
        out = _emit(self)
        out.pop("extra")
        return {**out, **thaw(self.extra)}


@dataclass(frozen=True)
class Contact(_Frozen):
    """The contact law (``contact``)."""

    law: str  #: mercurydpm, mercurydpm_stable, paper or kinetic
    neck_law: str  #: the kinetic law's neck growth: pokluda or staged
    sinter_type: str  #: the sinter law's flow
    softening: bool  #: whether the stiffness softens with temperature

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Output(_Frozen):
    """The output grid of a run (``integration.output``)."""

    mode: str  #: experiment, uniform or mercurydpm_rows
    rows: int  #: rows of the mercurydpm_rows grid
    n_times: int  #: points of the uniform grid
    dense_times: int  #: log-spaced points added to the experiment grid

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Quasistatic(_Frozen):
    """The adaptive integrator's settings (``integration.quasistatic``)."""

    rtol: float  #: relative tolerance [-]
    max_lag: float  #: largest lag [s]
    max_steps: int  #: most steps of one run

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Integration(_Frozen):
    """Time integration (``integration``)."""

    fidelity: str  #: auto, dynamic or quasistatic
    steps_per_collision: float  #: time steps per collision time [-]
    steps_per_pulse: float  #: time steps per laser pulse [-]
    max_time_step_s: float  #: largest time step [s]
    output: Output
    quasistatic: Quasistatic
    time_step_s: float | None = None  #: a fixed time step [s]; None: from the three above

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Absorption(_Frozen):
    """Where the absorbed laser fractions come from (``absorption``)."""

    source: str  #: raytrace or constant
    rays: int  #: rays of the trace
    method: str  #: the tracer's method
    particle1: float | None = None  #: constant absorbed fraction of particle 1 [-]
    particle2: float | None = None  #: constant absorbed fraction of particle 2 [-]

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Parameter(_Frozen):
    """A calibrated parameter (``parameters[i]``), or one a population adds (``role``)."""

    name: str  #: the case's name of it
    model: str | None  #: the model parameter it sets; None for a population's own
    unit: str  #: SI unit (the model parameter's)
    lower: float  #: lower bound of the box [unit]
    upper: float  #: upper bound of the box [unit]
    scale: str = "log"  #: sampling scale: log or linear
    role: str | None = None  #: spread, effect or slope of a population; None: a model parameter
    experiments: tuple[str, ...] | None = None  #: experiments it applies to; None: all
    default: float | None = None  #: value of a plain simulate; None: the box centre

    @classmethod
    def from_mapping(cls, mapping, key: str, file=None) -> "Parameter":
        if isinstance(mapping, Mapping) and "model" not in mapping and "name" in mapping:
            # a case file's parameter sets the model parameter of its name
            mapping = {**mapping, "model": None if mapping.get("role") else mapping["name"]}
        return _build(cls, mapping, key, file)

    def to_mapping(self) -> dict:
        return _emit(self, always=("model",))


@dataclass(frozen=True)
class PairScene(_Frozen):
    """An experiment's own scene values over the case's (``experiments[i].scene``)."""

    laser_energy_J: float | None = None  #: irradiated energy [J]; None: the case's
    radius_m: float | None = None  #: particle radius [m]; None: the case's, else the material's

    def to_mapping(self) -> dict:
        return _emit(self)


#: the blocks of an experiment a case file may leave out (kept apart from empty ones, so that
#: :meth:`Experiment.to_mapping` gives the file's mapping back)
_EXPERIMENT_BLOCKS = ("series", "noise", "weights", "scene", "fixed")


@dataclass(frozen=True)
class Experiment(_Frozen):
    """A measured pair (``experiments[i]``, ``holdout``) or one to predict (``predict[i]``)."""

    name: str
    neck_ratio: str | None = None  #: the neck-ratio CSV (absolute path); None: to predict
    temperature: str | None = None  #: the temperature CSV (absolute path)
    #: further measured series: observable -> {"file": CSV (absolute path), "column": value column}
    series: Mapping[str, Mapping] = EMPTY
    description: str | None = None  #: of a pair to predict
    #: measured series: observable -> (times [s], values in the file's unit)
    data: Mapping[str, tuple] = EMPTY
    noise: Mapping[str, Mapping] = EMPTY  #: observable -> noise settings
    weights: Mapping[str, float] = EMPTY  #: observable -> series weight
    scene: PairScene = PairScene()
    fixed: Mapping[str, float] = EMPTY  #: model parameter -> value [SI] for this pair
    given_blocks: frozenset = field(default=frozenset(), repr=False, compare=False)

    def __post_init__(self):
        # a series given as lists (a case built in memory) is a pair of arrays like a loaded one
        object.__setattr__(self, "data", {k: tuple(np.asarray(a) for a in series) for k, series in self.data.items()})
        super().__post_init__()

    @classmethod
    def from_mapping(cls, mapping, key: str, file=None) -> "Experiment":
        scene = _build(PairScene, mapping.get("scene", {}), f"{key}.scene", file) \
            if isinstance(mapping, Mapping) else None
        out = _build(cls, mapping, key, file, scene=scene)
        return dataclasses.replace(out, given_blocks=frozenset(b for b in _EXPERIMENT_BLOCKS if b in mapping))

    @property
    def data_files(self) -> dict:
        """Observable -> the CSV file (absolute path) its measured series was read from."""
        files = {obs: path for obs, path in (("neck_ratio", self.neck_ratio), ("temperature", self.temperature))
                 if path is not None}
        return {**files, **{obs: spec["file"] for obs, spec in self.series.items()}}

    def with_series(self, observable: str, times_s, values) -> "Experiment":
        """The experiment with its ``observable`` series replaced by ``(times_s, values)``."""
        return dataclasses.replace(self, data=FrozenMap({**self.data, observable: (np.asarray(times_s),
                                                                                  np.asarray(values))}))

    def to_mapping(self) -> dict:
        out = _emit(self)
        for block in _EXPERIMENT_BLOCKS:
            if not out[block] and block not in self.given_blocks:
                del out[block]
        out["data"] = {k: tuple(v) for k, v in self.data.items()}
        return out


@dataclass(frozen=True)
class Spread(_Frozen):
    """The prior of a population's spread tau (``population.spread``)."""

    upper: float  #: tau is uniform on (0, upper) [the effect's unit]

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Covariate(_Frozen):
    """A population's trend with an experiment property (``population.covariate``)."""

    name: str  #: laser_energy_J or radius_m
    slope_bound: float  #: the slope's box is (-slope_bound, slope_bound)

    def to_mapping(self) -> dict:
        return _emit(self)


@dataclass(frozen=True)
class Population(_Frozen):
    """Partial pooling of one shared parameter over the experiments (``population``).

    The first six fields are the case file's; the others are what :func:`load_case` resolves
    (:func:`sintercal.config.case._expand_population`).
    """

    parameter: str  #: the pooled calibrated parameter
    scale: str  #: log (the shift multiplies by exp(u)) or linear (adds u)
    spread: Spread
    effect_bound: float | None = None  #: as given; None: the default bound
    covariate: Covariate | None = None
    #: the shared value is the pairs' mean and the effects sum to zero (the last one derived;
    #: with a covariate the shared value and slope are the pairs' own line, the effects orthogonal
    #: to the covariate too, the last two derived); None: not centred (left out of the mapping,
    #: so that the store key of every other case stays what it was)
    centred: bool | None = None
    model: str | None = None  #: the pooled model parameter
    spread_name: str | None = None  #: the spread parameter's name
    effects: Mapping[str, str] | None = None  #: experiment -> its effect parameter's name
    bound: float | None = None  #: the effects' box is (-bound, bound)
    derived: str | None = None  #: centred: the last effect's name (minus the sum of the others)
    #: centred about a trend: the second-last effect's name (it and the last are derived so that
    #: the effects sum to zero and are orthogonal to the covariate)
    derived_trend: str | None = None
    slope_name: str | None = None  #: the trend's slope parameter (with a covariate)
    covariate_reference: float | None = None  #: mean covariate of the calibrated pairs
    covariate_values: Mapping[str, float] | None = None  #: experiment -> relative covariate x

    @classmethod
    def from_mapping(cls, mapping, key: str, file=None) -> "Population":
        if not isinstance(mapping, Mapping):
            raise ConfigError("must be a mapping", file=file, key=key, value=mapping)
        spread = _build(Spread, mapping.get("spread", {}), f"{key}.spread", file) if "spread" in mapping else None
        covariate = (_build(Covariate, mapping["covariate"], f"{key}.covariate", file)
                     if mapping.get("covariate") is not None else None)
        return _build(cls, mapping, key, file,
                      **({"spread": spread} if spread else {}), covariate=covariate)

    def to_mapping(self) -> dict:
        return _emit(self)


# --------------------------------------------------------------------------------------- case

@dataclass(frozen=True)
class Case(_Frozen):
    """A loaded case (:func:`sintercal.config.load_case`).

    ``material`` is the loaded material (read-only; its keys are the material schema's, plus
    ``source_file`` and ``melting_temperature_K``); ``fixed`` maps model parameters to SI values;
    ``experiments`` are the calibrated pairs, ``holdout_experiment`` the one ``holdout`` names
    (None without), ``predict`` the pairs never measured.
    """

    name: str
    material: Mapping[str, Any]
    scene: Scene
    contact: Contact
    integration: Integration
    absorption: Absorption
    likelihood: str = "bayesian"  #: bayesian or grainlearning
    fixed: Mapping[str, float] = EMPTY
    parameters: tuple[Parameter, ...] = ()
    experiments: tuple[Experiment, ...] = ()
    holdout_experiment: Experiment | None = None
    population: Population | None = None
    predict: tuple[Experiment, ...] = ()
    holdout: str | None = None  #: the held-out experiment's name
    description: str | None = None
    filter: Mapping[str, Any] | None = None  #: filter settings over the workflow's
    source_file: str | None = None  #: the case file
    source_files: tuple[str, ...] = ()  #: the case file, then the files it extends
    source_dir: str | None = None  #: the case file's directory (absolute)

    @classmethod
    def from_mapping(cls, mapping: Mapping, file: str | None = None) -> "Case":
        """The case of a resolved mapping (the form :meth:`to_mapping` gives).

        Raises
        ------
        ConfigError
            Naming ``file`` (default: the mapping's ``source_file``) and the key of a missing,
            unknown or ill-typed entry.
        """
        if not isinstance(mapping, Mapping):
            raise ConfigError("a case must be a mapping", file=file, value=type(mapping).__name__)
        file = file or mapping.get("source_file")
        m = thaw(mapping)
        # the schema's defaults, for a case built in memory (a loaded one has them already)
        loader._apply_defaults(m, loader._schema("case"))
        integration = m.get("integration", {})
        sections = {
            "scene": _build(Scene, _scene_mapping(m, file), "scene", file, laser=(
                _build(Laser, m["scene"]["laser"], "scene.laser", file)
                if m.get("scene", {}).get("laser") else None), extra=FrozenMap(_scene_extra(m))),
            "contact": _build(Contact, m.get("contact"), "contact", file),
            "integration": _build(Integration, integration, "integration", file,
                                  output=_build(Output, integration.get("output"), "integration.output", file),
                                  quasistatic=_build(Quasistatic, integration.get("quasistatic"),
                                                     "integration.quasistatic", file)),
            "absorption": _build(Absorption, m.get("absorption"), "absorption", file),
            "parameters": tuple(Parameter.from_mapping(p, f"parameters.{i}", file)
                                for i, p in enumerate(m.get("parameters", []))),
            "experiments": tuple(Experiment.from_mapping(e, f"experiments.{i}", file)
                                 for i, e in enumerate(m.get("experiments", []))),
            "predict": tuple(Experiment.from_mapping(e, f"predict.{i}", file)
                             for i, e in enumerate(m.get("predict", []))),
            "holdout_experiment": (Experiment.from_mapping(m["holdout_experiment"], "holdout", file)
                                   if m.get("holdout_experiment") else None),
            "population": (Population.from_mapping(m["population"], "population", file)
                           if m.get("population") is not None else None),
        }
        if not isinstance(m.get("material"), Mapping):
            raise ConfigError("must be the loaded material (a mapping)", file=file, key="material",
                              value=m.get("material"))
        for name, value in m.get("fixed", {}).items():
            if _expected("float", value):
                raise ConfigError("must be a number", file=file, key=f"fixed.{name}", value=value)
        return _build(cls, m, "", file, **sections)

    def to_mapping(self) -> dict:
        """The case as a plain mapping (dicts and lists; series as arrays), key for key the one
        it was built from: what the store key hashes."""
        return _emit(self, always=("holdout_experiment", "population"))

    # -------------------------------------------------------------------------- derived cases

    def experiment(self, name: str) -> Experiment:
        """The calibrated experiment called ``name``."""
        for exp in self.experiments:
            if exp.name == name:
                return exp
        raise InputError(f"case {self.name!r} has no experiment {name!r}; known: "
                       f"{[e.name for e in self.experiments]}")

    def with_experiment(self, experiment: Experiment) -> "Case":
        """The case with its calibrated or held-out experiment of that name replaced."""
        if self.holdout_experiment is not None and self.holdout_experiment.name == experiment.name:
            return dataclasses.replace(self, holdout_experiment=experiment)
        self.experiment(experiment.name)  # an unknown name is refused
        return dataclasses.replace(self, experiments=tuple(experiment if e.name == experiment.name else e
                                                           for e in self.experiments))

    def with_changes(self, changes: Mapping[str, Any]) -> "Case":
        """The case with dotted-path changes of its mapping, e.g. ``{"scene.end_time_s": 1.0}``
        (a list index is a number; None removes the key), built and checked again by
        :meth:`from_mapping` (an unknown or ill-typed key is a ConfigError naming it)."""
        mapping = self.to_mapping()
        for path, value in changes.items():
            node, (*head, last) = mapping, path.split(".")
            for key in head:
                node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
            if isinstance(node, list):
                node[int(last)] = value
            elif value is None:
                node.pop(last, None)
            else:
                node[last] = value
        return Case.from_mapping(mapping, self.source_file)

    def with_fixed(self, **values: float) -> "Case":
        """The case with model parameters fixed at ``values`` [SI] over its own fixed ones."""
        return dataclasses.replace(self, fixed=FrozenMap({**self.fixed, **values}))


def _scene_mapping(m: dict, file) -> dict:
    """The scene block without the settings of another scene kind (:attr:`Scene.extra`)."""
    scene = m.get("scene")
    if not isinstance(scene, Mapping):
        raise ConfigError("missing key" if scene is None else "must be a mapping", file=file, key="scene")
    extra = _scene_extra(m)
    return {k: v for k, v in scene.items() if k not in extra and k != "laser"}


def _scene_extra(m: dict) -> dict:
    scene = m.get("scene") or {}
    if not isinstance(scene, Mapping) or scene.get("kind") is None:
        return {}  # a pair scene: an unknown key is refused (by _build)
    known = {f.name for f in dataclasses.fields(Scene)}
    return {k: v for k, v in scene.items() if k not in known}
