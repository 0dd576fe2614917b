"""What a scene kind declares, and the batch model the filter calibrates (scene-independent parts).

A scene kind (:class:`SceneKind`) is a simulated setup of a case -- today the laser-heated and the
isothermal particle pair (:mod:`.pair`) -- with the observables it can be compared with. Its
``build`` returns a :class:`SceneModel`: the callable ``theta[N, p] -> {series: (times, curves)}``
the filter runs. Every series of a case is one (experiment, observable) pair, named
``"<experiment>.<observable's likelihood name>"``, because observables are measured at different
times and the data are never interpolated (the simulation is).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import Case


@dataclass(frozen=True)
class Observable:
    """One measurable quantity of a scene.

    Attributes
    ----------
    name : str
        Its name in the likelihood (SI), e.g. ``temperature_K``.
    unit : str
        SI unit of the likelihood's values.
    offset : float
        Added to the case's data values to reach SI (degC -> K: 273.15).
    run_key : str
        The array ``[N, K]`` of a run (:meth:`SceneModel.runs`) that is compared with it.
    default_noise : dict
        The noise model of a series when the case sets none (likelihood ``bayesian``;
        :class:`sintercal.calibration.noise.NoiseModel` fields).
    report : tuple
        ``(name, unit, offset)`` in the data files' (report) units.
    """

    name: str
    unit: str
    offset: float
    run_key: str
    default_noise: dict
    report: tuple = ()


@dataclass(frozen=True)
class SceneKind:
    """One kind of simulated scene (``scene.kind`` of a case).

    Attributes
    ----------
    name : str
        The registry key.
    observables : dict
        Case observable (the key of ``experiments[].data``) -> :class:`Observable`.
    build : callable
        ``build(case, absorption, temperature_mode)`` -> :class:`SceneModel`.
    summary : str
        One line for messages and docs.
    """

    name: str
    observables: dict
    build: Callable
    summary: str = ""


def dataset_name(experiment: str, observable: Observable) -> str:
    """Name of one (experiment, observable) series in the observations and simulations."""
    return f"{experiment}.{observable.name}"


class SceneModel:
    """The callable the filter runs: ``theta[N, p] -> {series: (times, curves[N, 1, T])}``.

    A scene kind's model implements :meth:`runs`; ``last_runs`` keeps the full output of the
    latest call for the caller to store.
    """

    def __init__(self, case: Case, kind: SceneKind):
        self.case = case
        self.kind = kind
        self.last_runs = None

    def runs(self, theta) -> dict:
        """``{experiment: {"times_s": [K], <run_key>: [N, K], ...}}`` for samples ``theta[N, p]``."""
        raise NotImplementedError

    def __call__(self, theta) -> dict:
        self.last_runs = self.runs(theta)
        return to_simulations(self.case, self.last_runs, self.kind)


def to_simulations(case: Case, runs: dict, kind: SceneKind) -> dict:
    """Curves of a scene model's runs (or gathered batches) in the calibration's format.

    Returns ``{dataset: (times_s[K], curves[N, 1, K])}`` for every measured (experiment,
    observable): each observable's ``run_key`` array on the run's output grid.
    """
    sims = {}
    for exp in case.experiments:
        run = runs[exp.name]
        for observable in exp.data:
            obs = kind.observables[observable]
            sims[dataset_name(exp.name, obs)] = (np.asarray(run["times_s"], dtype=float),
                                                    np.asarray(run[obs.run_key])[:, None, :])
    return sims
