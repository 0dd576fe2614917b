"""posterior.nc: ArviZ's standard groups, units on every variable, az.loo and az.summary on it."""

import warnings

import numpy as np
import pytest

from sintercal.calibration import Experiment, IterativeFilter, ParameterSpace, pooled
from sintercal.calibration.likelihood import compute_log_likelihood


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A line fitted to two series: a neck ratio with fixed sigma and AR(1) residuals, and a
    temperature [K] whose sigma is marginalised."""
    from sintercal.io.netcdf import write_inference_data

    x, t = np.linspace(0, 1, 9), np.linspace(0, 1, 7)
    y, temp = 0.3 + 2.0 * x, 300.0 + 20.0 * t + np.array([0.5, -0.4, 0.2, 0.0, -0.3, 0.6, -0.1])
    space = ParameterSpace([{"name": "a", "lower": -1, "upper": 1, "unit": "-"},
                            {"name": "b", "lower": 0, "upper": 4, "unit": "1/s"}])
    obs = [Experiment("line.neck_ratio", x, ("neck_ratio",), y,
                      noise={"kind": "fixed", "sigma": 0.05, "correlation": "ar1",
                             "correlation_time_s": 0.1}),
           Experiment("line.temperature_K", t, ("temperature_K",), temp,
                      noise={"kind": "estimated", "scale": 1.0})]

    def model(theta):
        return {"line.neck_ratio": (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :]),
                "line.temperature_K": (t, (300.0 + 10 * theta[:, 1:] * t[None])[:, None, :])}

    f = IterativeFilter(space, obs, {"n_samples": 100, "max_num_components": 1}, seed=0)
    recs = [r for r in f.run(model, 12) if r.analysed]
    path = tmp_path_factory.mktemp("nc") / "posterior.nc"
    write_inference_data(path, space, f.observations, recs, pooled(recs), seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FutureWarning of ArviZ 0.2x, unknown groups
        import arviz as az

        idata = az.from_netcdf(path)
    return az, idata, f.observations, recs, model


def test_standard_groups_and_units_on_every_variable(calibrated):
    _, idata, obs, recs, _ = calibrated
    assert {"posterior", "log_likelihood", "sample_stats", "posterior_predictive",
            "observed_data"} <= set(idata.groups())
    units = {"a": "1", "b": "1/s", "line.neck_ratio": "1", "line.temperature": "K"}
    for group in idata.groups():
        ds = idata[group]
        for name, var in {**ds.data_vars, **ds.coords}.items():
            if var.dtype.kind in "fiub":
                assert "units" in var.attrs, (group, name)
            if name in units and group != "weighted_samples":
                assert var.attrs["units"] == units[name], (group, name)
    assert idata.observed_data["line.temperature_time"].attrs["units"] == "s"
    assert idata.log_likelihood["time_s"].attrs["units"] == "s"
    np.testing.assert_array_equal(idata.observed_data["line.temperature"].values,
                                  obs["line.temperature_K"].values[0])
    assert idata.posterior["a"].shape[0] == 1 and abs(float(idata.posterior["b"].mean()) - 2.0) < 0.2


def test_pointwise_log_likelihood_sums_to_the_filter_s(calibrated):
    _, idata, obs, recs, model = calibrated
    ll = idata.log_likelihood["measurements"]
    assert ll.shape == (1, idata.posterior.sizes["draw"], 9 + 7)
    assert list(np.unique(ll["series"].values)) == ["line.neck_ratio", "line.temperature"]
    total = idata.sample_stats["log_likelihood"].values[0]
    np.testing.assert_allclose(ll.values[0].sum(axis=1), total, rtol=1e-12, atol=1e-9)
    # and both equal the likelihood of the drawn parameters, recomputed from scratch
    theta = np.column_stack([idata.posterior["a"].values[0], idata.posterior["b"].values[0]])
    np.testing.assert_allclose(total, compute_log_likelihood(obs, model(theta), len(theta)),
                               rtol=1e-12, atol=1e-9)
    lp = idata.sample_stats["lp"].values[0]
    np.testing.assert_array_equal(lp, total)  # every draw inside the box: log prior 0
    w = idata.weighted_samples["weight"].values
    assert w.size == sum(r.n_samples for r in recs) and abs(w.sum() - 1) < 1e-12


def test_replicated_measurements_scatter_around_the_model(calibrated):
    _, idata, _, _, _ = calibrated
    pp = idata.posterior_predictive["line.neck_ratio"].values[0]
    model = idata.model_prediction["line.neck_ratio"].values[0]
    resid = pp - model
    assert abs(resid.std() - 0.05) < 0.005  # the fixed sigma
    assert 0.1 < np.corrcoef(resid[:, :-1].ravel(), resid[:, 1:].ravel())[0, 1] < 0.5  # phi 0.29


def test_loo_and_summary_run(calibrated):
    az, idata, _, _, _ = calibrated
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pareto k of a 100-sample toy
        loo = az.loo(idata, pointwise=True)
    assert loo["n_data_points"] == 16 and np.isfinite(loo["elpd_loo"])
    ll = idata.log_likelihood["measurements"].values[0]
    lppd = float(np.sum(np.log(np.mean(np.exp(ll), axis=0))))
    assert loo["elpd_loo"] <= lppd + 1e-9 and loo["p_loo"] > 0
    summary = az.summary(idata, var_names=["a", "b"], kind="stats")
    assert list(summary.index) == ["a", "b"]
    np.testing.assert_allclose(summary.loc["b", "mean"], float(idata.posterior["b"].mean()),
                               atol=1e-3)


def test_each_series_noise_sigma_is_a_posterior_variable(calibrated):
    """The fixed sigma is constant at its value; the marginalised one varies by draw, around the
    residual scale of the temperature series (its six residuals of ~0.4 K)."""
    _, idata, _, _, _ = calibrated
    fixed = idata.posterior["sigma_line.neck_ratio"]
    assert fixed.attrs["units"] == "1" and np.allclose(fixed.values, 0.05)
    learned = idata.posterior["sigma_line.temperature"]
    assert learned.attrs["units"] == "K" and learned.values.std() > 0
    assert 0.2 < float(np.median(learned.values)) < 2.0


def test_a_grid_of_correlation_times_splits_by_the_chain_rule_of_its_mixture(tmp_path):
    """A series whose likelihood averages over correlation times is split point by point as the
    mixture's chain rule (each point's conditional under the grid models, weighted by their
    posterior given the earlier points): its terms add up to the likelihood the filter weighted,
    az.loo sees one term per measured point, and the replicated measurements are finite."""
    from sintercal.io.netcdf import write_inference_data

    x = np.linspace(0, 1, 15)
    y = 0.3 + 2.0 * x + 0.02 * np.sin(9 * x)
    space = ParameterSpace([{"name": "a", "lower": -1, "upper": 1}, {"name": "b", "lower": 0, "upper": 4}])
    obs = [Experiment("line.neck_ratio", x, ("neck_ratio",), y,
                      noise={"scale": 0.01, "correlation": "ar1", "correlation_time_s": [0.0, 0.2]})]

    def model(theta):
        return {"line.neck_ratio": (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :])}

    f = IterativeFilter(space, obs, {"n_samples": 100, "max_num_components": 1}, seed=0)
    recs = [r for r in f.run(model, 12) if r.analysed]
    path = tmp_path / "posterior.nc"
    write_inference_data(path, space, f.observations, recs, pooled(recs), seed=3)
    import xarray as xr

    post = xr.open_dataset(path, group="posterior", engine="h5netcdf")
    assert "sigma_line.neck_ratio" in post and float(post["sigma_line.neck_ratio"].min()) > 0
    ll = xr.open_dataset(path, group="log_likelihood", engine="h5netcdf")
    terms = ll[next(iter(ll.data_vars))].values[0]           # [draw, observation]
    assert terms.shape[1] == x.size
    total = xr.open_dataset(path, group="sample_stats", engine="h5netcdf")["log_likelihood"].values[0]
    np.testing.assert_allclose(terms.sum(axis=1), total, rtol=1e-10, atol=1e-8)
    assert np.isfinite(xr.open_dataset(path, group="posterior_predictive", engine="h5netcdf")["line.neck_ratio"]).all()


def test_replicated_measurements_of_a_grid_series_take_each_draws_own_correlation_time():
    """A series whose likelihood averages correlation times (0, 5 s): draws whose residuals are
    white replicate white noise, draws whose residuals follow AR(1) at 5 s replicate noise
    correlated at 5 s (lag-1 exp(-dt/5 s) = 0.95 at dt = 0.25 s), not one time for all draws."""
    from sintercal.calibration import Experiment, NoiseModel, Observations
    from sintercal.calibration.pointwise import measurement_noise
    from sintercal.io.netcdf import _replicates

    times = np.linspace(0.0, 10.0, 41)
    noise = NoiseModel("estimated", scale=0.05, shape=1.0, correlation="ar1", correlation_time_s=[0.0, 5.0])
    obs = Observations([Experiment("row.neck_ratio", times, ("neck_ratio",), np.zeros((1, times.size)),
                                   noise=noise)])
    rng = np.random.default_rng(4)
    n = 300
    white = 0.05 * rng.standard_normal((n, times.size))
    slow = measurement_noise(NoiseModel("fixed", sigma=0.05, correlation="ar1", correlation_time_s=5.0),
                             np.full(n, 0.05), times, rng)
    curves = np.concatenate([white, slow])[:, None, :]
    replicated, _ = _replicates(obs, {"row.neck_ratio": (times, curves)}, np.random.default_rng(5))
    e = replicated["row.neck_ratio"] - curves[:, 0, :]

    def lag1(x):
        x = x - x.mean(axis=1, keepdims=True)
        return float(np.mean(np.sum(x[:, 1:] * x[:, :-1], axis=1) / np.sum(x * x, axis=1)))

    assert abs(lag1(e[:n])) < 0.1
    assert lag1(e[n:]) > 0.6  # a finite series' lag-1 estimate is biased low from 0.95
    assert lag1(e[n:]) > lag1(e[:n]) + 0.5
