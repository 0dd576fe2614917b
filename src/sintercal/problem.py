"""A loaded case as a calibration problem; the batch model comes from its scene (:mod:`sintercal.scenes`).

The observables, their SI units in the likelihood and their default noise models are declared by
the case's scene kind (the pair's: ``neck_ratio`` [-] and ``temperature_K`` [K]). Each (experiment,
observable) pair becomes its own :class:`sintercal.calibration.Experiment` named
``"<experiment>.<observable>"`` because observables are measured at different times and the data
are never interpolated (the simulation is).

Construction only: the case's settings are read and checked in :mod:`sintercal.config`
(:mod:`sintercal.config.noise`: the series counted and their noise settings), prediction from a
calibrated posterior is :mod:`sintercal.predictive`.
"""

from __future__ import annotations

import numpy as np

from .config import Case
from .scenes import build_model, dataset_name, observable_of, scene_kind, to_simulations as _to_simulations
from .scenes.pair import (KELVIN, LASER_PAIR, TEMPERATURE_MODES, BatchModel, pair_temperature, scenes,
                          simulate_samples)

__all__ = ["KELVIN", "OBSERVABLES", "TEMPERATURE_MODES", "BatchModel", "build_model", "pair_temperature", "scenes",
           "simulate_samples", "to_simulations"]

#: the pair scene's observables as (likelihood name, unit, offset): what the pair predictions report
OBSERVABLES = {key: (o.name, o.unit, o.offset) for key, o in LASER_PAIR.observables.items()}


def to_simulations(case: Case, runs: dict) -> dict:
    """Curves of a scene model's runs (or gathered batches) in the calibration's format:
    ``{dataset: (times_s[K], curves[N, 1, K])}`` (:func:`sintercal.scenes.to_simulations`)."""
    return _to_simulations(case, runs, scene_kind(case))


def space_from_case(case: Case):
    """:class:`~sintercal.calibration.ParameterSpace` of a case's ``parameters`` list."""
    from sintercal.calibration import ParameterSpace

    pop = case.population
    prior = None if not pop else {"spread": pop.spread_name, "effects": list(pop.effects.values()),
                                  "bound": pop.bound, "derived": pop.derived}
    if pop and pop.derived_trend:  # centred about the trend: the effects' covariates constrain them
        prior.update(derived_trend=pop.derived_trend,
                     covariate=[pop.covariate_values[e] for e in pop.effects])
    return ParameterSpace([{"name": p.name, "lower": p.lower, "upper": p.upper,
                            "unit": p.unit, "scale": p.scale} for p in case.parameters],
                          population=prior)


def noise_model(case: Case, index: int, observable: str):
    """The :class:`~sintercal.calibration.noise.NoiseModel` of one series of a case (its settings
    over the scene observable's default noise model, :func:`sintercal.config.noise.noise_spec`),
    or a :class:`ConfigError` naming the case file and key."""
    from sintercal.calibration.noise import NoiseModel
    from sintercal.config.noise import noise_key, noise_spec
    from sintercal.errors import ConfigError

    default = observable_of(case, index, observable).default_noise
    try:
        return NoiseModel.from_dict(noise_spec(case, index, observable, default))
    except ConfigError as exc:
        setting = exc.key.split(".", 1)[1]  # "noise.sigma" -> "sigma"
        raise ConfigError(exc.message, file=case.source_file,
                          key=f"{noise_key(index, observable)}.{setting}", value=exc.value) from None


def observations_from_case(case: Case):
    """:class:`~sintercal.calibration.Observations`: one series per (experiment, observable).

    Each series carries its noise model (``experiments[].noise``, completed by the scene
    observable's default) and its ``weight`` (``experiments[].weights``: the ``grainlearning``
    likelihood multiplies its chi-square by it; under ``bayesian`` only 0, dropping the series,
    is allowed: :func:`sintercal.config.noise.counted_series`). A noise model the series' times
    break (a step far shorter than its correlation time), a Matern correlation matrix that is
    singular, or that cannot share its group's
    sigma is refused naming the case file and key.
    """
    from sintercal.calibration import Experiment, Observations
    from sintercal.calibration.noise import matern32_factor
    from sintercal.config.noise import counted_series, noise_key
    from sintercal.errors import ConfigError

    bayesian = case.likelihood == "bayesian"
    series, groups = [], {}
    for i, observable, w in counted_series(case):
        exp = case.experiments[i]
        times, values = exp.data[observable]
        obs = observable_of(case, i, observable)
        here = noise_key(i, observable)
        noise = noise_model(case, i, observable) if bayesian else None
        close = noise.close_steps(times) if noise is not None else []
        if len(close):
            k = int(close[0])
            raise ConfigError(f"correlated ({noise.correlation}) residuals across {float(times[k])!r} -> "
                              f"{float(times[k + 1])!r} s, "
                              f"{float(times[k + 1] - times[k]):.3g} s apart against a correlation "
                              f"time of {noise.correlation_time_s!r} s: a jump there would outweigh "
                              f"every other point of the series; add the time to "
                              f"correlation_breaks_s (a discontinuity) or drop one point",
                              file=case.source_file, key=f"{here}.correlation_breaks_s",
                              value=list(noise.correlation_breaks_s))
        if noise is not None and noise.correlation == "matern32":
            for length in noise.correlation_grid or (noise.correlation_time_s,):
                try:  # a singular correlation matrix has no density: refuse it before any run
                    if length > 0:
                        matern32_factor(times, length, noise.correlation_breaks_s)
                except ValueError as exc:
                    raise ConfigError(str(exc), file=case.source_file, key=f"{here}.correlation_time_s",
                                      value=length) from None
        if noise is not None and noise.group is not None:
            first = groups.setdefault(noise.group, (noise, here, np.asarray(times, float)))
            conflict = noise.sharing_conflict(first[0])
            if conflict is not None:
                setting, what = conflict
                raise ConfigError(f"noise group {noise.group!r} shares one sigma: {what} at {first[1]}",
                                  file=case.source_file, key=f"{here}.{setting}",
                                  value=getattr(noise, setting))
            if noise.one_curve and not np.array_equal(first[2], np.asarray(times, float)):
                raise ConfigError(f"noise group {noise.group!r} is one curve (one_curve), but this "
                                  f"series' {len(times)} times differ from the {first[2].size} of "
                                  f"{first[1]}: copies of one curve share its times",
                                  file=case.source_file, key=f"{here}.one_curve",
                                  value=noise.one_curve)
        series.append(Experiment(dataset_name(exp.name, obs), times, (obs.name,),
                                 np.asarray(values, dtype=float) + obs.offset, weight=w, noise=noise))
    return Observations(series)


def settings_from_config(filter_cfg: dict, case: Case | None = None):
    """:class:`~sintercal.calibration.FilterSettings` from the workflow config's ``filter`` block,
    with the case's ``likelihood`` and the case's own ``filter`` block over it."""
    from sintercal.calibration import FilterSettings
    from sintercal.config.case_types import thaw
    from sintercal.errors import ConfigError

    cfg = dict(filter_cfg)
    if case is None:
        return FilterSettings.from_dict(cfg)
    own = thaw(case.filter or {})
    cfg.update(own, likelihood=case.likelihood)
    try:
        return FilterSettings.from_dict(cfg)
    except ConfigError as exc:
        if exc.key not in own:
            raise
        raise ConfigError(exc.message, file=case.source_file, key=f"filter.{exc.key}",
                          value=exc.value) from None
