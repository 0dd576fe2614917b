"""The posterior as an ArviZ ``InferenceData`` NetCDF file (``results/{case}/posterior.nc``).

ArviZ's standard groups (one chain; ``draw`` = equal-weight draws resampled from the pooled
weighted samples; SI values, a CF-style ``units`` attribute on every numeric variable):

``posterior``
    One variable per calibrated parameter, dims ``(chain, draw)``, and ``sigma_<series or noise
    group>`` [the series' unit]: the measurement noise sigma at each draw, drawn from its posterior
    given that draw's residuals (the members of a noise group share one).
``log_likelihood``
    ``measurements`` [1], dims ``(chain, draw, observation)``: the pointwise log-likelihood of
    each draw at every measured point the likelihood counts
    (:mod:`sintercal.calibration.pointwise`: innovation terms for AR(1) series, Student-t terms
    given earlier points where sigma is marginalised), with coordinates ``series`` and ``time_s``
    [s] along ``observation``. One variable, so that ``arviz.loo(idata)`` scores the whole case;
    one series: ``ll.sel(observation=ll.series == "ps_e19.neck_ratio")``. A series that
    averages its likelihood over a grid of correlation times is split by the chain rule of that
    mixture (each point's conditional under the grid's models, weighted by their posterior given
    the earlier points).
``sample_stats``
    ``lp`` (log prior in the box's unit coordinates -- 0 inside for a box prior, the effects'
    normal density in a pooled case -- plus the log-likelihood),
    ``log_likelihood`` (the total), ``weight`` (the drawn sample's pooled importance weight),
    ``pooled_sample`` and ``iteration`` (which evaluated sample each draw is).
``posterior_predictive``
    One variable per series (named ``<experiment>.<observable>``, no unit suffix), dims
    ``(chain, draw, <series>_time)``: a replicated measurement, each draw's simulation plus
    measurement noise with the sigma its series (or noise group) has at that draw, drawn from
    its posterior, and its correlation (for a grid of correlation times: the time drawn from its
    posterior at that draw).
``observed_data``
    The measured series, dims ``(<series>_time,)``; the time coordinates carry ``units = "s"``.

Not in ArviZ's scheme (ArviZ loads them with a warning about unknown groups):

``model_prediction``
    Each draw's noise-free simulation at the measured times (what ``predictive.csv`` bands).
``weighted_samples``
    Every evaluated sample with its normalised pooled weight and log-likelihood: the filter's
    own representation, which the equal-weight draws only approximate.

``arviz.from_netcdf`` opens it; ``arviz.summary``, ``arviz.loo`` and ``arviz.plot_ppc`` work on it.
"""

from __future__ import annotations

import numpy as np

#: ArviZ's standard groups this file holds
STANDARD_GROUPS = ("posterior", "log_likelihood", "sample_stats", "posterior_predictive",
                   "observed_data")
#: every group, in order (the last two are not in ArviZ's scheme)
GROUPS = STANDARD_GROUPS + ("model_prediction", "weighted_samples")
#: name of the pointwise log-likelihood variable
LOG_LIKELIHOOD_VAR = "measurements"


def _at_time(noise, tau: float):
    """The noise model of a grid at one of its correlation times ``tau`` [s] (0: independent)."""
    import dataclasses

    if tau == 0.0:
        return dataclasses.replace(noise, correlation="none", correlation_time_s=None, correlation_breaks_s=())
    return dataclasses.replace(noise, correlation_time_s=tau)


def _replicates(observations, draw_sims, rng) -> tuple[dict, dict]:
    """``({series: x + noise [n_draws, T]}, {noise key: sigma [n_draws]})``: a new measurement of
    every series at every draw, and the noise sigma of each series or noise group at each draw
    (drawn once per group: its members share it). A series whose likelihood averages a grid of
    correlation times draws one time per draw from its posterior given that draw's residuals,
    then sigma given that time, and its noise is correlated with that time."""
    from sintercal.calibration.likelihood import grouped_sums, noise_key
    from sintercal.calibration.pointwise import measurement_noise

    sums = grouped_sums([(exp, draw_sims[exp.name][1]) for exp in observations])
    picks, sigmas = {}, {}
    for key, (noise, s, n, log_det) in sums.items():
        if np.ndim(s) == 2:
            picks[key] = noise.draw_correlation_given(s, n, rng, log_det)
        sigmas[key] = noise.draw_sigma_given(s, n, rng, log_det, pick=picks.get(key))
    out = {}
    for exp in observations:
        key = noise_key(exp)
        x = draw_sims[exp.name][1][:, 0, :]
        if key not in picks:
            out[exp.name] = x + measurement_noise(exp.noise, sigmas[key], exp.times, rng)
            continue
        noisy = np.empty_like(x)
        for g in np.unique(picks[key]):
            rows = picks[key] == g
            noisy[rows] = x[rows] + measurement_noise(_at_time(exp.noise, exp.noise.correlation_grid[g]),
                                                      sigmas[key][rows], exp.times, rng)
        out[exp.name] = noisy
    return out, sigmas


def write_inference_data(path, space, observations, records, pool, seed=0, n_draws=None):
    """Write ``path``: the :data:`GROUPS` as NetCDF4 groups (h5netcdf), written with xarray alone
    (importing ArviZ only to write costs a pipeline job seconds).

    Parameters
    ----------
    path : path-like
    space : ParameterSpace
    observations : Observations
        The calibrated series (SI: neck ratio [1], temperature [K]).
    records : list of IterationRecord
        The analysed iterations.
    pool : dict
        :func:`sintercal.calibration.pooled` of ``records``.
    seed : int
        Seed of the resampling and of the replicated measurements.
    n_draws : int, optional
        Equal-weight draws; default the number of pooled samples with positive weight (at most
        4000).

    Without a noise model per series (the ``grainlearning`` likelihood) there is no pointwise
    log-likelihood: ``log_likelihood`` is left out and ``posterior_predictive`` holds the
    noise-free simulations.
    """
    import datetime

    import xarray as xr

    from sintercal import __version__
    from sintercal.calibration import interpolate_curves
    from sintercal.calibration.likelihood import noise_key
    from sintercal.calibration.naming import cf_unit, series_name, split_observable
    from sintercal.calibration.pointwise import observations_pointwise
    from sintercal.calibration.summary import resample_equal_weights

    w = np.where(np.isfinite(pool["weights"]), pool["weights"], 0.0)
    n = int(n_draws or min(4000, max(1, int(np.sum(w > 0)))))
    root = np.random.SeedSequence(int(seed), spawn_key=(2**20,))
    rng_draws, rng_noise = (np.random.default_rng(s) for s in root.spawn(2))
    idx = resample_equal_weights(w / w.sum(), n, rng_draws)
    theta = pool["theta"][idx]
    one = {"units": "1"}
    coords = {"chain": ("chain", [0], one), "draw": ("draw", np.arange(n), one)}
    chain_draw = ("chain", "draw")
    posterior = xr.Dataset({name: (chain_draw, theta[None, :, j], {"units": cf_unit(unit)})
                            for j, (name, unit) in enumerate(zip(space.names, space.units))},
                           coords=coords)

    draw_sims = {exp.name: (exp.times, interpolate_curves(*pool["curves"][exp.name], exp.times)[idx])
                 for exp in observations}
    bayesian = all(exp.noise is not None for exp in observations)
    replicated, sigmas = _replicates(observations, draw_sims, rng_noise) if bayesian else (None, {})
    for key, sigma in sigmas.items():  # each series' (or noise group's) sigma: a latent variable too
        members = [exp for exp in observations if noise_key(exp) == key]
        unit = split_observable(members[0].observables[0])[1]
        label = key[1] if key[0] == "group" else series_name(key[1])
        posterior[f"sigma_{label}"] = xr.DataArray(
            np.asarray(sigma, dtype=float)[None], dims=chain_draw, coords=coords,
            attrs={"units": unit, "long_name": f"measurement noise sigma of {label}",
                   "series": " ".join(series_name(e.name) for e in members)})
    predictive, model, observed = {}, {}, {}
    for exp in observations:
        name, dim = series_name(exp.name), f"{series_name(exp.name)}_time"
        observable, unit = split_observable(exp.observables[0])
        attrs = {"units": unit, "observable": observable}
        time = {dim: (dim, exp.times, {"units": "s", "long_name": "time"})}
        curve = draw_sims[exp.name][1][None, :, 0, :]
        model[name] = xr.DataArray(curve, dims=chain_draw + (dim,), coords={**coords, **time},
                                   attrs=attrs)
        predictive[name] = (model[name] if replicated is None else
                            model[name].copy(data=replicated[exp.name][None]))
        observed[name] = xr.DataArray(exp.values[0], dims=(dim,), coords=time, attrs=attrs)

    ll_total = pool["log_likelihood"][idx]
    pointwise = {}
    if bayesian:
        terms = observations_pointwise(observations, draw_sims)
        names = [series_name(k) for k, t in terms.items() for _ in range(t.shape[1])]
        times = np.concatenate([observations[k].times for k in terms])
        pointwise[LOG_LIKELIHOOD_VAR] = xr.DataArray(
            np.concatenate(list(terms.values()), axis=1)[None], dims=chain_draw + ("observation",),
            coords={**coords, "observation": ("observation", np.arange(len(names)), one),
                    "series": ("observation", np.array(names, dtype=object)),
                    "time_s": ("observation", times, {"units": "s"})},
            attrs={"units": "1", "long_name": "pointwise log-likelihood (chain rule over each "
                                              "series or noise group, in time order)"})
    sample_stats = xr.Dataset(
        {"lp": (chain_draw, (space.log_prior(theta) + ll_total)[None],
                {"units": "1", "long_name": "log prior (unit coordinates of the box) + "
                                            "log-likelihood"}),
         "log_likelihood": (chain_draw, ll_total[None], {"units": "1"}),
         "weight": (chain_draw, w[idx][None],
                    {"units": "1", "long_name": "pooled importance weight of the drawn sample"}),
         "pooled_sample": (chain_draw, idx[None], {"units": "1"}),
         "iteration": (chain_draw, np.concatenate(
             [np.full(r.n_samples, r.iteration) for r in records if r.analysed])[idx][None],
             {"units": "1"})}, coords=coords)

    done = [r for r in records if r.analysed]
    last = done[-1]
    sample = {"sample": ("sample", np.arange(w.size), one)}
    weighted = xr.Dataset(
        {name: ("sample", pool["theta"][:, j], {"units": cf_unit(unit)})
         for j, (name, unit) in enumerate(zip(space.names, space.units))}
        | {"weight": ("sample", w, one), "log_likelihood": ("sample", pool["log_likelihood"], one),
           "iteration": ("sample", np.concatenate([np.full(r.n_samples, r.iteration)
                                                   for r in done]), one)},
        coords=sample,
        attrs={"beta": float(last.beta) if last.beta is not None else np.nan,
               "at_posterior": int(last.at_posterior), "converged": int(bool(last.converged)),
               "log_evidence": float(last.log_evidence) if last.log_evidence is not None else np.nan,
               "log_evidence_se": float(last.log_evidence_se)
               if last.log_evidence_se is not None else np.nan,
               "weighting": "deterministic-mixture importance weights over all iterations",
               "scheme": "not an ArviZ group: the pooled weighted samples the draws come from"})
    stamp = {"created_at": datetime.datetime.now(datetime.timezone.utc).isoformat(),
             "inference_library": "sintercal", "inference_library_version": __version__}
    groups = {"posterior": posterior, "log_likelihood": xr.Dataset(pointwise) if pointwise else None,
              "sample_stats": sample_stats, "posterior_predictive": xr.Dataset(predictive),
              "observed_data": xr.Dataset(observed), "model_prediction": xr.Dataset(model),
              "weighted_samples": weighted}
    path = str(path)
    mode = "w"
    for name in GROUPS:
        ds = groups[name]
        if ds is None:
            continue
        ds.attrs.update(stamp)
        ds.to_netcdf(path, mode=mode, group=name, engine="h5netcdf")
        mode = "a"
    return path
