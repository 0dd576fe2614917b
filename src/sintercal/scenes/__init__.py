"""The scene registry: which simulated setup a case calibrates, and the observables it declares.

:func:`build_model` returns the batch model the filter calibrates for a case, from the case's scene
kind (``scene.kind``; default: ``laser_pair`` with a laser, otherwise ``isothermal_pair``). A new
kind -- N particles, another geometry -- is one module with a :class:`SceneKind` and its
:class:`SceneModel`, registered with :func:`register_scene`; the filter (:mod:`sintercal.calibration`)
and the problem construction (:mod:`sintercal.problem`) read its observables from here and need no
change (docs/calibration.md, "Adding a scene").
"""

from __future__ import annotations

from ..config import Case
from ..errors import ConfigError
from .base import Observable, SceneKind, SceneModel, dataset_name, to_simulations
from .pair import ISOTHERMAL_PAIR, LASER_PAIR, pair_kind

__all__ = ["Observable", "SCENE_KINDS", "SceneKind", "SceneModel", "build_model", "dataset_name",
           "observable_of", "register_scene", "scene_kind", "to_simulations"]

#: scene kind name -> :class:`SceneKind`
SCENE_KINDS: dict[str, SceneKind] = {k.name: k for k in (LASER_PAIR, ISOTHERMAL_PAIR)}


def register_scene(kind: SceneKind) -> SceneKind:
    """Add a scene kind to :data:`SCENE_KINDS` (a name already taken by another kind is refused)."""
    if SCENE_KINDS.get(kind.name, kind) is not kind:
        raise ValueError(f"scene kind {kind.name!r} is registered already")
    SCENE_KINDS[kind.name] = kind
    return kind


def scene_kind(case: Case) -> SceneKind:
    """The :class:`SceneKind` of a loaded case (``scene.kind``, or its pair scene)."""
    name = case.scene.kind
    if name is None:
        return pair_kind(case)
    if name not in SCENE_KINDS:
        raise ConfigError(f"unknown scene kind; known: {', '.join(sorted(SCENE_KINDS))}",
                          file=case.source_file, key="scene.kind", value=name)
    return SCENE_KINDS[name]


def observable_of(case: Case, index: int, observable: str) -> Observable:
    """The scene's :class:`Observable` of series ``observable`` of experiment ``index``, or a
    :class:`ConfigError` naming the case file and key."""
    kind = scene_kind(case)
    if observable not in kind.observables:
        raise ConfigError(f"the {kind.name} scene observes {', '.join(kind.observables)} only",
                          file=case.source_file, key=f"experiments.{index}.{observable}",
                          value=observable)
    return kind.observables[observable]


def build_model(case: Case, absorption=None, temperature_mode: str = "mean") -> SceneModel:
    """The batch model ``theta[N, p] -> {series: (times, curves[N, 1, T])}`` the filter calibrates.

    Parameters
    ----------
    case : Case
        A loaded case.
    absorption : path, tuple or None
        The pair scenes' absorption table (:class:`sintercal.scenes.pair.BatchModel`); other kinds
        may ignore it.
    temperature_mode : str
        How a pair's two particle temperatures become the measured one.
    """
    kind = scene_kind(case)
    for i, exp in enumerate(case.experiments):
        for observable in exp.data:
            observable_of(case, i, observable)
    return kind.build(case, absorption, temperature_mode)
