"""Posterior-predictive checks: each flag is raised by the misfit it names and not by white noise."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sintercal.calibration import Experiment, Observations
from sintercal.calibration.checks import band_limit, lag1_autocorrelation, runs_test, series_checks
from sintercal.calibration.noise import NoiseModel, innovation_sum_of_squares, innovations


def _case(residual, noise, band=None, sigma=None):
    """One series of 40 points whose posterior-median prediction misses the data by ``residual``."""
    t = np.linspace(0.1, 4.0, 40)
    y = 0.2 + 0.1 * t
    obs = Observations([Experiment("pair.neck_ratio", t, ("neck_ratio",), y, noise=noise)])
    q50 = y + residual
    table = pd.DataFrame({"series": "pair.neck_ratio", "grid": "data", "time_s": t, "experiment": y,
                          "q50": q50})
    if band is not None:
        table["q05_measured"], table["q95_measured"] = q50 - band, q50 + band
    scale = noise.get("scale", noise.get("sigma"))
    return series_checks(obs, table, {"pair.neck_ratio": np.full(200, scale if sigma is None else sigma)})


def test_white_residuals_pass_every_check():
    rng = np.random.default_rng(11)
    out = _case(rng.normal(0, 0.01, 40), {"scale": 0.01}, band=0.0165)
    row = out.iloc[0]
    assert row["flags"] == "", row.to_dict()
    assert abs(row["lag1_innovation"]) < row["lag1_limit"] == pytest.approx(2 / np.sqrt(40))
    assert abs(row["runs_z"]) < 2


def test_a_shifted_curve_is_autocorrelated_has_few_runs_and_inflates_sigma():
    """The gross-misfit trial: the data lie 0.3 above the model over the first half and 0.3 below
    over the second; sigma grows to absorb it and the band of a measurement covers the points,
    so only the residuals' shape and the sigma tell."""
    rng = np.random.default_rng(2)
    r = np.r_[np.full(20, -0.3), np.full(20, 0.3)] + rng.normal(0, 0.005, 40)
    sigma = np.sqrt(np.mean(r ** 2))
    out = _case(r, {"scale": 0.01}, band=2 * sigma, sigma=sigma)
    flags = set(out.iloc[0]["flags"].split(";"))
    assert flags == {"autocorrelated", "few_runs", "sigma_inflated"}, flags
    assert out.iloc[0]["runs"] == 2


def test_alternating_residuals_have_too_many_runs():
    r = 0.01 * (-1.0) ** np.arange(40)
    flags = set(_case(r, {"scale": 0.01}, band=0.02).iloc[0]["flags"].split(";"))
    assert flags == {"autocorrelated", "many_runs"}  # lag-1 of an alternation is -1


def test_a_band_too_narrow_for_the_points_undercovers():
    rng = np.random.default_rng(5)
    out = _case(rng.normal(0, 0.01, 40), {"scale": 0.01}, band=0.004)
    assert out.iloc[0]["flags"] == "band_undercovers"
    assert out.iloc[0]["inside_90_limit"] == pytest.approx(band_limit(40))


def test_a_fixed_sigma_is_never_called_inflated():
    rng = np.random.default_rng(6)
    out = _case(rng.normal(0, 0.01, 40), {"kind": "fixed", "sigma": 0.001}, sigma=0.001)
    assert "sigma_inflated" not in out.iloc[0]["flags"]


def test_ar1_innovations_are_what_the_likelihood_sums():
    """The checks read the same innovations the AR(1) likelihood squares and sums, so a series
    that the likelihood decorrelates is checked decorrelated."""
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 2, 30))
    r = rng.normal(0, 1, (4, 30))
    e = innovations(r, t, "ar1", 0.2, (1.0,))
    s, _ = innovation_sum_of_squares(r, t, "ar1", 0.2, (1.0,))
    assert np.allclose(np.sum(e * e, axis=1), s, rtol=1e-13)
    noise = NoiseModel(correlation="ar1", correlation_time_s=0.2, correlation_breaks_s=(1.0,), scale=1.0)
    assert np.array_equal(noise.innovations(r[0], t), e[0])
    assert np.array_equal(innovations(r[0], t), r[0])


def test_correlated_draws_invert_the_innovations_and_carry_the_correlation():
    """correlate() is the inverse of innovations() (AR(1) and Matern-3/2, a break included), and
    the residuals it makes from independent draws have the model's correlation matrix; a grid's
    rows each take their own correlation time."""
    from sintercal.calibration.noise import correlate, matern32_factor

    rng = np.random.default_rng(12)
    t = np.sort(rng.uniform(0, 2, 30))
    e = rng.normal(0, 1, (5, 30))
    for correlation in ("ar1", "matern32"):
        r = correlate(e, t, correlation, 0.3, (1.0,))
        np.testing.assert_allclose(innovations(r, t, correlation, 0.3, (1.0,)), e, atol=1e-10)
    np.testing.assert_array_equal(correlate(e, t), e)
    z = rng.standard_normal((40_000, 30))
    cov = np.cov(correlate(z, t, "ar1", 0.3, (1.0,)), rowvar=False)
    expected = np.exp(-np.abs(t[:, None] - t[None, :]) / 0.3)
    across = (t[:, None] <= 1.0) != (t[None, :] <= 1.0)
    expected[across] = 0.0  # no correlation across the break
    np.testing.assert_allclose(cov, expected, atol=0.03)
    factor = matern32_factor(t, 0.3, (1.0,))
    cov = np.cov(correlate(z, t, "matern32", 0.3, (1.0,)), rowvar=False)
    np.testing.assert_allclose(cov, factor @ factor.T, atol=0.03)
    grid = NoiseModel(correlation="ar1", correlation_time_s=[0, 0.1, 0.5], scale=1.0)
    pick = np.array([0, 2, 1, 2, 0])
    out = grid.correlated(e, t, pick)
    for row, g in enumerate(pick):
        np.testing.assert_array_equal(out[row], correlate(e[row:row + 1], t, "ar1", (0, 0.1, 0.5)[g])[0])


def test_runs_and_lag1_of_known_sequences():
    assert runs_test([1, 1, -1, -1, 1])[0] == 3
    runs, mu, z = runs_test([1, -1] * 10)
    assert runs == 20 and mu == pytest.approx(11.0) and z > 3
    assert np.isnan(runs_test([1, 2, 3])[2])
    assert lag1_autocorrelation(np.ones(10)) == pytest.approx(0.9)


def test_conduction_floor_of_the_shipped_scenes():
    """Nu = 2 in still air: PS (R = 60 um, 53 degC) h >= 470 W/(m^2 K), PA12 (R = 125 um, 155 degC)
    h >= 286 W/(m^2 K); air's conductivity from the power law at 300 K and 400 K."""
    from sintercal.plausibility import air_conductivity_W_mK, conduction_floor_W_m2K

    assert air_conductivity_W_mK(300.0) == pytest.approx(0.0263)
    assert air_conductivity_W_mK(400.0) == pytest.approx(0.0338, rel=0.01)  # tabulated 0.0338
    assert conduction_floor_W_m2K(60e-6, 326.15) == pytest.approx(470.0, rel=0.01)
    assert conduction_floor_W_m2K(125e-6, 428.15) == pytest.approx(286.0, rel=0.01)


def test_table5_flags_what_breaks_physics():
    """Table 5 of a PS case whose h sits below the floor and whose absorbed energy exceeds the
    irradiated one flags both rows, and a parameter against its box as at_bound."""
    from pathlib import Path

    from sintercal.config import load_case
    from sintercal.io.tables import table5_rows

    case = load_case(Path(__file__).resolve().parents[1] / "config" / "cases" / "ps_e23.yaml")
    names = [p.name for p in case.parameters]
    post = pd.DataFrame({"parameter": names, "unit": [p.unit for p in case.parameters],
                         "mean": 1.0, "std": 0.1, "q05": 0.9, "q50": 1.0, "q95": 1.1, "best": 1.0,
                         "at_bound": [n == "emissivity" for n in names], "at_posterior": True})
    post.loc[post["parameter"] == "convection", ["q50"]] = 139.0
    energy = pd.DataFrame({"energy_uJ": [23.0], "mean": [6.3], "std": [0.5], "q05": [5.5],
                           "q50": [6.3], "q95": [7.5], "best": [6.2]})
    rows = table5_rows(case, post, energy).set_index("parameter")["flags"]
    assert rows["convection"] == "below_conduction_floor"
    assert rows["absorbed_over_irradiated"] == "absorbed_exceeds_irradiated"
    assert rows["emissivity"] == "at_bound"
    assert rows["surface_tension"] == ""


def test_a_grid_of_correlation_times_averages_the_likelihoods_it_holds():
    """With correlation_time_s a list, the likelihood is the mean over the grid of each time's
    own likelihood (0: independent residuals), for a marginalised sigma too; a group adds its
    members' sums per grid time before the average."""
    from sintercal.calibration.likelihood import grouped_sums

    rng = np.random.default_rng(8)
    t = np.sort(rng.uniform(0, 3, 25))
    r = np.cumsum(rng.normal(0, 0.01, (6, 25)), axis=1)  # random walks: strongly correlated
    grid = NoiseModel(scale=0.01, correlation="ar1", correlation_time_s=[0.0, 0.3, 1.0])
    each = [NoiseModel(scale=0.01, correlation="ar1", correlation_time_s=tau).log_likelihood(r, t)
            for tau in (0.3, 1.0)]
    each.insert(0, NoiseModel(scale=0.01).log_likelihood(r, t))
    expect = np.log(np.mean(np.exp(np.array(each)), axis=0))
    assert np.allclose(grid.log_likelihood(r, t), expect, rtol=0, atol=1e-10)
    assert np.mean(each[2]) > np.mean(each[0]) + 5  # random walks prefer the correlation
    exps = [Experiment(f"s{i}", t, ("y",), np.zeros(25),
                       noise={"scale": 0.01, "correlation": "ar1", "correlation_time_s": [0.0, 0.3, 1.0],
                              "group": "g"}) for i in range(2)]
    sums = grouped_sums([(exps[0], r[:, None, :]), (exps[1], r[::-1, None, :])])
    noise, s, n, log_det = sums[("group", "g")]
    joint = [NoiseModel(scale=0.01, correlation="ar1", correlation_time_s=tau) if tau else NoiseModel(scale=0.01)
             for tau in (0.0, 0.3, 1.0)]
    parts = [m.sum_of_squares(r, t) for m in joint]
    parts_rev = [m.sum_of_squares(r[::-1], t) for m in joint]
    per = [m.log_likelihood_of_sums(a[0] + b[0], 50, a[1] + b[1]) for m, a, b in zip(joint, parts, parts_rev)]
    assert np.allclose(noise.log_likelihood_of_sums(s, n, log_det),
                       np.log(np.mean(np.exp(np.array(per)), axis=0)), atol=1e-10)
    draws = noise.draw_sigma_given(s, n, np.random.default_rng(0), log_det)
    assert draws.shape == (6,) and np.all(draws > 0)


def test_a_bad_grid_of_correlation_times_is_refused():
    from sintercal.errors import ConfigError

    for grid in ([0.2], [0.2, 0.2], [-0.1, 0.2]):
        with pytest.raises(ConfigError, match="correlation_time_s"):
            NoiseModel(scale=0.01, correlation="ar1", correlation_time_s=grid)
    with pytest.raises(ConfigError, match="needs a correlation with a time scale"):
        NoiseModel(scale=0.01, correlation_time_s=[0.0, 0.2])


def test_checks_find_a_series_under_its_output_name():
    """The output files name a series without its unit (``pair.temperature``) while the
    likelihood's series is ``pair.temperature_K``: the checks match them and report the output
    name."""
    t = np.linspace(0.1, 4.0, 30)
    y = 330.0 + t
    obs = Observations([Experiment("pair.temperature_K", t, ("temperature_K",), y, noise={"scale": 1.5})])
    table = pd.DataFrame({"series": "pair.temperature", "grid": "data", "time_s": t,
                          "experiment": y - 273.15, "q50": y - 273.15 + 5.0})
    out = series_checks(obs, table, {"pair.temperature_K": np.full(50, 5.0)})
    assert list(out["series"]) == ["pair.temperature"]
    assert set(out.iloc[0]["flags"].split(";")) == {"autocorrelated", "sigma_inflated"}


def test_band_rms_is_the_sigma_of_a_normal_band():
    from sintercal.comparison import band_rms

    sigma = np.array([0.01, 0.02, 0.03])
    table = pd.DataFrame({"grid": "data", "observable": "neck_ratio", "q05_measured": -1.6448536269514722 * sigma,
                          "q95_measured": 1.6448536269514722 * sigma})
    assert band_rms(table, "neck_ratio") == pytest.approx(np.sqrt(np.mean(sigma ** 2)), rel=1e-12)
    assert np.isnan(band_rms(table, "temperature"))


def _shift_and_noise(rng, m, n_points, shift_sd, noise_sd):
    """m curves about 0: a shift common to the whole curve (a new pair's effect) plus white noise."""
    return shift_sd * rng.standard_normal((m, 1)) + noise_sd * rng.standard_normal((m, n_points))


def test_miss_calibration_of_a_shift_is_the_folded_normal_and_of_white_noise_near_one():
    """The RMSE/band-RMS ratios a calibrated band allows: for a shift common to the whole curve the
    ratio is |z| (5-95 %: 0.0627 and 1.9600, the folded normal's quantiles); for white noise over
    T = 400 points it concentrates at 1 (sd 1/sqrt(2T) = 0.035)."""
    from scipy import stats

    from sintercal.comparison import miss_calibration

    rng = np.random.default_rng(11)
    zero = np.zeros(400)
    shift = _shift_and_noise(rng, 40000, 400, 0.05, 0.0)
    _, lo, hi = miss_calibration(zero, zero, shift, np.full(400, 0.05 * stats.norm.ppf(0.95)))
    assert (lo, hi) == pytest.approx((stats.norm.ppf(0.525), stats.norm.ppf(0.975)), rel=0.03)
    white = _shift_and_noise(rng, 4000, 400, 0.0, 0.01)
    _, lo, hi = miss_calibration(zero, zero, white, np.full(400, 0.01 * stats.norm.ppf(0.95)))
    assert 1 - 2.2 * 0.035 < lo < 1 - 1.1 * 0.035 and 1 + 1.1 * 0.035 < hi < 1 + 2.2 * 0.035


def test_miss_quantile_is_uniform_for_an_observation_from_the_band_and_extreme_otherwise():
    """An observation drawn like the band's own draws falls at a uniform quantile of their RMSEs
    (Kolmogorov-Smirnov over 400 such observations, fixed seed); the median itself is at 0, and a
    miss far beyond the band at 1."""
    from scipy import stats

    from sintercal.comparison import miss_calibration

    rng = np.random.default_rng(5)
    median, half = np.linspace(0.2, 0.6, 25), np.full(25, 0.03)
    draws = median + _shift_and_noise(rng, 2000, 25, 0.03, 0.01)
    q = [miss_calibration(median + _shift_and_noise(rng, 1, 25, 0.03, 0.01)[0], median, draws, half)[0]
         for _ in range(400)]
    assert stats.kstest(q, "uniform").pvalue > 0.01
    assert miss_calibration(median, median, draws, half)[0] == 0.0
    assert miss_calibration(median + 1.0, median, draws, half)[0] == 1.0
    # a band too narrow (draws with half the spread of the observations) puts misses high
    narrow = median + _shift_and_noise(rng, 2000, 25, 0.015, 0.005)
    q_narrow = [miss_calibration(median + _shift_and_noise(rng, 1, 25, 0.03, 0.01)[0], median, narrow, half)[0]
                for _ in range(200)]
    assert np.mean(q_narrow) > 0.75
    with pytest.raises(ValueError, match="25 observed points"):
        miss_calibration(median, median, draws[:, :24], half)


def test_members_of_a_noise_group_need_one_grid_of_correlation_times():
    from sintercal.calibration.likelihood import grouped_sums
    from sintercal.errors import InputError

    t = np.linspace(0.1, 2.0, 10)
    a = Experiment("a", t, ("y",), np.zeros(10), noise={"scale": 0.01, "correlation": "ar1",
                                                        "correlation_time_s": [0.0, 0.2], "group": "g"})
    b = Experiment("b", t, ("y",), np.zeros(10), noise={"scale": 0.01, "correlation": "ar1",
                                                        "correlation_time_s": [0.0, 0.4], "group": "g"})
    x = np.zeros((3, 1, 10))
    with pytest.raises(InputError, match="correlation-time grids"):
        grouped_sums([(a, x), (b, x)])
