"""A loaded case as a calibration problem, and the batch model around the engine.

Observables and units used by the likelihood (SI): ``neck_ratio`` [-] and ``temperature_K`` [K].
Each (experiment, observable) pair becomes its own :class:`sintercal.calibration.Experiment`
named ``"<experiment>.<observable>"`` because the two observables are measured at different times
and the data are never interpolated (the simulation is).

Construction only: the case's settings are read and checked in :mod:`sintercal.config`
(:mod:`sintercal.config.noise`: the series counted and their noise settings), prediction from a
calibrated posterior is :mod:`sintercal.predictive`.
"""

from __future__ import annotations

import time

import numpy as np

KELVIN = 273.15
#: case observable -> (likelihood observable name, unit, offset added to the case's values)
OBSERVABLES = {"neck_ratio": ("neck_ratio", "-", 0.0), "temperature": ("temperature_K", "K", KELVIN)}
#: How a simulated pair temperature is compared with the measured one.
TEMPERATURE_MODES = ("mean", "max", "particle1", "particle2")


def dataset_name(experiment: str, observable: str) -> str:
    """Name of one (experiment, observable) series in the observations and simulations."""
    return f"{experiment}.{OBSERVABLES[observable][0]}"


def space_from_case(case: dict):
    """:class:`~sintercal.calibration.ParameterSpace` of a case's ``parameters`` list."""
    from sintercal.calibration import ParameterSpace

    pop = case.get("population")
    prior = None if not pop else {"spread": pop["spread_name"], "effects": list(pop["effects"].values()),
                                  "bound": pop["bound"]}
    return ParameterSpace([{"name": p["name"], "lower": p["lower"], "upper": p["upper"],
                            "unit": p["unit"], "scale": p["scale"]} for p in case["parameters"]],
                          population=prior)


def noise_model(case: dict, index: int, observable: str):
    """The :class:`~sintercal.calibration.noise.NoiseModel` of one series of a case
    (:func:`sintercal.config.noise.noise_spec`: defaults completed), or a :class:`ConfigError`
    naming the case file and key."""
    from sintercal.calibration.noise import NoiseModel
    from sintercal.config.noise import noise_key, noise_spec
    from sintercal.errors import ConfigError

    try:
        return NoiseModel.from_dict(noise_spec(case, index, observable))
    except ConfigError as exc:
        setting = exc.key.split(".", 1)[1]  # "noise.sigma" -> "sigma"
        raise ConfigError(exc.message, file=case.get("source_file"),
                          key=f"{noise_key(index, observable)}.{setting}", value=exc.value) from None


def observations_from_case(case: dict):
    """:class:`~sintercal.calibration.Observations`: one series per (experiment, observable).

    Each series carries its noise model (``experiments[].noise``, completed by
    :data:`sintercal.config.noise.DEFAULT_NOISE`) and its ``weight`` (``experiments[].weights``:
    the ``grainlearning`` likelihood multiplies its chi-square by it; under ``bayesian`` only 0,
    dropping the series, is allowed: :func:`sintercal.config.noise.counted_series`). A noise
    model the series' times break (an AR(1) step far shorter than its correlation time) or that
    cannot share its group's sigma is refused naming the case file and key.
    """
    from sintercal.calibration import Experiment, Observations
    from sintercal.config.noise import counted_series, noise_key
    from sintercal.errors import ConfigError

    bayesian = case.get("likelihood", "bayesian") == "bayesian"
    series, groups = [], {}
    for i, observable, w in counted_series(case):
        exp = case["experiments"][i]
        times, values = exp["data"][observable]
        name, _, offset = OBSERVABLES[observable]
        here = noise_key(i, observable)
        noise = noise_model(case, i, observable) if bayesian else None
        close = noise.close_steps(times) if noise is not None else []
        if len(close):
            k = int(close[0])
            raise ConfigError(f"AR(1) residuals across {float(times[k])!r} -> {float(times[k + 1])!r} s, "
                              f"{float(times[k + 1] - times[k]):.3g} s apart against a correlation "
                              f"time of {noise.correlation_time_s!r} s: a jump there would outweigh "
                              f"every other point of the series; add the time to "
                              f"correlation_breaks_s (a discontinuity) or drop one point",
                              file=case.get("source_file"), key=f"{here}.correlation_breaks_s",
                              value=list(noise.correlation_breaks_s))
        if noise is not None and noise.group is not None:
            first = groups.setdefault(noise.group, (noise, here, np.asarray(times, float)))
            conflict = noise.sharing_conflict(first[0])
            if conflict is not None:
                setting, what = conflict
                raise ConfigError(f"noise group {noise.group!r} shares one sigma: {what} at {first[1]}",
                                  file=case.get("source_file"), key=f"{here}.{setting}",
                                  value=getattr(noise, setting))
            if noise.one_curve and not np.array_equal(first[2], np.asarray(times, float)):
                raise ConfigError(f"noise group {noise.group!r} is one curve (one_curve), but this "
                                  f"series' {len(times)} times differ from the {first[2].size} of "
                                  f"{first[1]}: copies of one curve share its times",
                                  file=case.get("source_file"), key=f"{here}.one_curve",
                                  value=noise.one_curve)
        series.append(Experiment(dataset_name(exp["name"], observable), times, (name,),
                                 np.asarray(values, dtype=float) + offset, weight=w, noise=noise))
    return Observations(series)


def settings_from_config(filter_cfg: dict, case: dict | None = None):
    """:class:`~sintercal.calibration.FilterSettings` from the workflow config's ``filter`` block,
    with the case's ``likelihood``."""
    from sintercal.calibration import FilterSettings

    cfg = dict(filter_cfg)
    if case is not None:
        cfg["likelihood"] = case.get("likelihood", "bayesian")
    return FilterSettings.from_dict(cfg)


def scenes(case: dict, absorption=None) -> dict:
    """``{experiment_name: PairScene}`` for every experiment of a case.

    ``absorption`` is the ``(r0, dr, e1, e2)`` table; ``None`` lets the engine use the case's own
    ``absorption`` block (constant source or no laser).
    """
    from sintercal.engine import build_scene

    return {e["name"]: build_scene(case, experiment=e["name"], absorption=absorption)
            for e in case["experiments"]}


def pair_temperature(temperature_K: np.ndarray, mode: str = "mean") -> np.ndarray:
    """Reduce simulated particle temperatures ``[N, 2, K]`` to the measured pair temperature ``[N, K]``."""
    if mode == "mean":
        return temperature_K.mean(axis=1)
    if mode == "max":
        return temperature_K.max(axis=1)
    if mode in ("particle1", "particle2"):
        return temperature_K[:, int(mode[-1]) - 1]
    raise ValueError(f"temperature mode {mode!r}; known: {TEMPERATURE_MODES}")


def simulate_samples(case: dict, samples: np.ndarray, scene_by_experiment: dict,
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
    names = [p["name"] for p in case["parameters"]]
    if samples.shape[1] != len(names):
        raise ValueError(f"samples have {samples.shape[1]} columns, case {case['name']!r} "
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


def to_simulations(case: dict, runs: dict) -> dict:
    """Curves of :func:`simulate_samples` (or gathered batches) in the calibration's format.

    Returns ``{dataset: (times_s[K], curves[N, 1, K])}`` for every measured (experiment, observable).

    The curves are on the engine's output grid: the steps just below and above every measured
    time, so that linear interpolation onto the data's times never extrapolates, and (``experiment``
    output mode) a dense log-spaced grid on which the figures draw the model.
    """
    sims = {}
    for exp in case["experiments"]:
        run = runs[exp["name"]]
        for observable, (times, _) in exp["data"].items():
            curve = run["neck_ratio"] if observable == "neck_ratio" else run["pair_temperature_K"]
            sims[dataset_name(exp["name"], observable)] = (np.asarray(run["times_s"], dtype=float),
                                                           curve[:, None, :])
    return sims


class BatchModel:
    """The callable the filter runs: ``theta[N, p] -> {series: (times, curves[N, 1, T])}``.

    Parameters
    ----------
    case : dict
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

    def __init__(self, case: dict, absorption=None, temperature_mode: str = "mean"):
        from sintercal.io.absorption import engine_absorption

        self.case = case
        self.temperature_mode = temperature_mode
        table = absorption if isinstance(absorption, tuple) else engine_absorption(case, absorption)
        self.scenes = scenes(case, table)
        self.last_runs = None

    def runs(self, theta) -> dict:
        """:func:`simulate_samples` of ``theta`` (the engine's full output)."""
        return simulate_samples(self.case, theta, self.scenes, self.temperature_mode)

    def __call__(self, theta) -> dict:
        self.last_runs = self.runs(theta)
        return to_simulations(self.case, self.last_runs)
