"""The particle pair scenes (laser-heated and isothermal): the engine's batch model of a case.

Observables (SI in the likelihood): ``neck_ratio`` [-] of both kinds and, with a laser,
``temperature`` (the pair temperature, data in degC, ``temperature_K`` in the likelihood).
"""

from __future__ import annotations

import time

import numpy as np

from ..config import Case
from .base import Observable, SceneKind, SceneModel

KELVIN = 273.15
#: How a simulated pair temperature is compared with the measured one.
TEMPERATURE_MODES = ("mean", "max", "particle1", "particle2")

#: noise model of each observable when a case sets none (likelihood bayesian): sigma^2 estimated
#: under a weak inverse-gamma prior around the expected measurement error -- digitised neck ratios
#: ~0.01, camera temperatures ~1.5 K -- with independent residuals (docs/calibration.md)
NECK_RATIO = Observable("neck_ratio", "-", 0.0, "neck_ratio",
                        {"kind": "estimated", "scale": 0.01, "shape": 1.0}, ("neck_ratio", "-", 0.0))
TEMPERATURE = Observable("temperature_K", "K", KELVIN, "pair_temperature_K",
                         {"kind": "estimated", "scale": 1.5, "shape": 1.0}, ("temperature", "degC", -KELVIN))


def pair_kind(case: Case) -> SceneKind:
    """The pair scene of a case: ``laser_pair`` with a laser, otherwise ``isothermal_pair``."""
    return LASER_PAIR if case.scene.laser else ISOTHERMAL_PAIR


def scenes(case: Case, absorption=None) -> dict:
    """``{experiment_name: PairScene}`` for every experiment of a case.

    ``absorption`` is the ``(r0, dr, e1, e2)`` table; ``None`` lets the engine use the case's own
    ``absorption`` block (constant source or no laser).
    """
    from sintercal.engine import build_scene

    return {e.name: build_scene(case, experiment=e.name, absorption=absorption)
            for e in case.experiments}


def pair_temperature(temperature_K: np.ndarray, mode: str = "mean") -> np.ndarray:
    """Reduce simulated particle temperatures ``[N, 2, K]`` to the measured pair temperature ``[N, K]``."""
    if mode == "mean":
        return temperature_K.mean(axis=1)
    if mode == "max":
        return temperature_K.max(axis=1)
    if mode in ("particle1", "particle2"):
        return temperature_K[:, int(mode[-1]) - 1]
    raise ValueError(f"temperature mode {mode!r}; known: {TEMPERATURE_MODES}")


def simulate_samples(case: Case, samples: np.ndarray, scene_by_experiment: dict,
                     temperature_mode: str = "mean") -> dict:
    """Run the engine for samples ``theta[N, p]`` (columns = the case's parameter names).

    Returns
    -------
    dict
        ``{experiment: {"times_s", "neck_ratio" [N, K], "temperature_K" [N, 2, K],
        "pair_temperature_K" [N, K], "regime" [N, K], "absorbed_over_irradiated" [N], "status" [N],
        "handover_s" [N], "lag" [N], "wall_time_s", "dt_s", "fidelity"}}`` (``regime``: the
        sintering stage of every output row, :data:`sintercal.engine.layout.REGIME_NAMES`;
        ``absorbed_over_irradiated``: the absorbed laser energy over E_in, NaN without a laser); ``handover_s`` is when each sample went quasi-static (0: throughout,
        inf: never) and ``lag`` the validity number of its quasi-static part (NaN: none).
    """
    from sintercal.engine import absorbed_over_irradiated, simulate
    from sintercal.engine.scene import model_values

    samples = np.atleast_2d(np.asarray(samples, dtype=float))
    names = [p.name for p in case.parameters]
    if samples.shape[1] != len(names):
        raise ValueError(f"samples have {samples.shape[1]} columns, case {case.name!r} "
                         f"calibrates {len(names)}: {names}")
    out = {}
    for exp_name, scene in scene_by_experiment.items():
        columns = {n: samples[:, j].copy() for j, n in enumerate(names)}
        values = model_values(case, columns, experiment=exp_name)
        t0 = time.perf_counter()
        res = simulate(scene, values, n=len(samples))
        wall = time.perf_counter() - t0
        out[exp_name] = {"times_s": np.asarray(res.times_s, dtype=float),
                         "neck_ratio": np.asarray(res.neck_ratio, dtype=float),
                         "temperature_K": np.asarray(res.temperature_K, dtype=float),
                         "pair_temperature_K": pair_temperature(np.asarray(res.temperature_K,
                                                                           dtype=float),
                                                                temperature_mode),
                         "regime": np.asarray(res.regime, dtype=np.int64),
                         "absorbed_over_irradiated": absorbed_over_irradiated(res, scene.laser_energy_J),
                         "status": np.asarray(res.status, dtype=np.int64),
                         "handover_s": np.asarray(res.handover_s, dtype=float),
                         "lag": np.asarray(res.lag, dtype=float),
                         "dt_s": float(scene.dt), "wall_time_s": float(wall), "fidelity": res.fidelity}
    return out


class BatchModel(SceneModel):
    """The particle pair's batch model (:class:`SceneModel`): the engine run on every experiment.

    Parameters
    ----------
    case : Case
        A loaded case.
    absorption : path, tuple or None
        The material's absorption table: its file (``absorption_fit.h5``) or the table
        ``(r0, dr, e1, e2)`` itself (:func:`sintercal.io.absorption.absorption_table`); used only
        when the case's laser takes the traced absorption.
    temperature_mode : str
        How the two particle temperatures become the measured one (:data:`TEMPERATURE_MODES`).

    ``last_runs`` keeps the engine's full output of the latest call (statuses, fidelity hand-over,
    wall time) for the caller to store.
    """

    def __init__(self, case: Case, absorption=None, temperature_mode: str = "mean", kind: SceneKind | None = None):
        from sintercal.io.absorption import engine_absorption

        super().__init__(case, kind or pair_kind(case))
        self.temperature_mode = temperature_mode
        table = absorption if isinstance(absorption, tuple) else engine_absorption(case, absorption)
        self.scenes = scenes(case, table)
        refuse_unread_parameters(case, self.scenes)

    def runs(self, theta) -> dict:
        """:func:`simulate_samples` of ``theta`` (the engine's full output)."""
        return simulate_samples(self.case, theta, self.scenes, self.temperature_mode)


def refuse_unread_parameters(case: Case, scene_by_experiment: dict) -> None:
    """A calibrated model parameter must reach the engine: one that the case's contact law never
    reads (a viscosity under a spring law, a spring stiffness under the kinetic law) would come
    out with its prior as its posterior, in the tables like a result. Read means that two values
    inside its box (at 30 % and 70 % of it, in its scale) give different parameter matrices in at
    least one of its experiments.

    Raises
    ------
    ConfigError
        Naming the case file and the parameter's key.
    """
    from sintercal.errors import ConfigError

    def inside(par, fraction):
        if par.scale == "log":
            return par.lower * (par.upper / par.lower) ** fraction
        return par.lower + fraction * (par.upper - par.lower)

    for i, par in enumerate(case.parameters):
        if par.role or par.model is None:  # a population's spread, effects, slope: not the law's
            continue
        names = [n for n in scene_by_experiment if par.experiments is None or n in par.experiments]
        if names and not any(not np.array_equal(scene_by_experiment[n].matrix({par.model: inside(par, 0.3)}, 1),
                                      scene_by_experiment[n].matrix({par.model: inside(par, 0.7)}, 1))
                   for n in names):
            raise ConfigError(f"contact law {case.contact.law!r} never reads model parameter "
                              f"{par.model!r}: its posterior would be its prior; calibrate it under a "
                              f"law that uses it, or drop it", file=case.source_file,
                              key=f"parameters.{i}.name", value=par.name)


def _build(case: Case, absorption=None, temperature_mode: str = "mean") -> BatchModel:
    return BatchModel(case, absorption, temperature_mode)


LASER_PAIR = SceneKind("laser_pair", {"neck_ratio": NECK_RATIO, "temperature": TEMPERATURE}, _build,
                       "two equal spheres heated by a laser pulse (the engine; docs/engine.md)")
ISOTHERMAL_PAIR = SceneKind("isothermal_pair", {"neck_ratio": NECK_RATIO}, _build,
                            "two equal spheres at the chamber temperature (the engine; docs/engine.md)")
