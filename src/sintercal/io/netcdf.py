"""The posterior as an ArviZ ``InferenceData`` NetCDF file (``results/{case}/posterior.nc``).

Groups: ``posterior`` (equal-weight draws resampled from the pooled weighted samples; one chain),
``posterior_predictive`` (each draw's simulated series at the observation times), ``observed_data``
(the series), ``weighted_samples`` (every evaluated sample with its normalised posterior weight and
log-likelihood: the filter's own representation, which the resampled draws only approximate).
``arviz.from_netcdf`` opens it; ``arviz.summary`` and ``arviz.plot_posterior`` work on it. Units
are in each variable's ``units`` attribute.
"""

from __future__ import annotations

import numpy as np


#: the InferenceData groups this file holds, in order
GROUPS = ("posterior", "posterior_predictive", "observed_data", "weighted_samples")


def write_inference_data(path, space, observations, records, pool, seed=0, n_draws=None):
    """Write ``path``: the :data:`GROUPS` as NetCDF4 groups (h5netcdf), in ArviZ's InferenceData
    layout (``chain``/``draw`` dimensions, one chain), written with xarray alone (importing ArviZ
    only to write costs a pipeline job seconds). ``n_draws`` defaults to the number of pooled
    samples with positive weight (at most 4000)."""
    import datetime

    import xarray as xr

    from sintercal import __version__
    from sintercal.calibration import interpolate_curves
    from sintercal.calibration.summary import resample_equal_weights

    w = pool["weights"]
    n = int(n_draws or min(4000, max(1, int(np.sum(w > 0)))))
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(2**20,)))
    idx = resample_equal_weights(w, n, rng)
    theta = pool["theta"]
    draws = {"chain": [0], "draw": np.arange(n)}
    posterior = xr.Dataset({name: (("chain", "draw"), theta[idx, j][None], {"units": unit})
                            for j, (name, unit) in enumerate(zip(space.names, space.units))},
                           coords=draws)
    predictive, observed = {}, {}
    for exp in observations:
        times, curves = pool["curves"][exp.name]
        x = interpolate_curves(times, curves[idx], exp.times)[:, 0, :]
        var = exp.name.replace(".", "__")
        time_dim = f"time_{var}"
        predictive[var] = xr.DataArray(x[None], dims=("chain", "draw", time_dim),
                                       coords={**draws, time_dim: exp.times})
        observed[var] = xr.DataArray(exp.values[0], dims=(time_dim,), coords={time_dim: exp.times})
    done = [r for r in records if r.analysed]
    last = done[-1]
    weighted = xr.Dataset(
        {name: ("sample", theta[:, j], {"units": unit})
         for j, (name, unit) in enumerate(zip(space.names, space.units))}
        | {"weight": ("sample", w), "log_likelihood": ("sample", pool["log_likelihood"]),
           "iteration": ("sample", np.concatenate([np.full(r.n_samples, r.iteration)
                                                   for r in done]))},
        attrs={"beta": float(last.beta) if last.beta is not None else np.nan,
               "at_posterior": int(last.at_posterior), "converged": int(bool(last.converged)),
               "log_evidence": float(last.log_evidence) if last.log_evidence is not None else np.nan,
               "log_evidence_se": float(last.log_evidence_se)
               if last.log_evidence_se is not None else np.nan,
               "weighting": "deterministic-mixture importance weights over all iterations"})
    stamp = {"created_at": datetime.datetime.now(datetime.timezone.utc).isoformat(),
             "inference_library": "sintercal", "inference_library_version": __version__}
    groups = dict(zip(GROUPS, (posterior, xr.Dataset(predictive), xr.Dataset(observed), weighted)))
    path = str(path)
    for i, (name, ds) in enumerate(groups.items()):
        ds.attrs.update(stamp)
        ds.to_netcdf(path, mode="w" if i == 0 else "a", group=name, engine="h5netcdf")
    return path
