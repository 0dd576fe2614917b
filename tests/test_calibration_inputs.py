"""Bad input gives clear errors naming the argument and value; failed samples are excluded."""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from sintercal.calibration import (Experiment, FailedSampleWarning, FilterSettings, Observations,
                                   Parameter, ParameterSpace, analyse, compute_misfit,
                                   initial_samples, interpolate_curves, solve_sigma, start,
                                   unit_variances)
from sintercal.errors import ConfigError, InputError

sys.path.insert(0, str(Path(__file__).parent / "data" / "calibration"))
import toy  # noqa: E402


@pytest.mark.parametrize("times, match", [
    ([0.0, np.nan, 2.0], r"NaN/inf at indices \[1\]"),
    ([0.0, 2.0, 1.0], r"strictly increasing; times\[1\]=2.0 >= times\[2\]=1.0"),
    ([0.0, 1.0, 1.0], r"strictly increasing"),
])
def test_bad_experiment_times(times, match):
    with pytest.raises(InputError, match=match) as e:
        Experiment("ps_e192", times, ("neck",), [0.1, 0.2, 0.3])
    assert "ps_e192" in str(e.value)


def test_bad_experiment_values_and_weights():
    with pytest.raises(InputError, match=r"shape \(d=2, T=3\), got \(3,\)"):
        Experiment("e", [0, 1, 2], ("a", "b"), [1, 2, 3])
    with pytest.raises(InputError, match="NaN"):
        Experiment("e", [0, 1, 2], ("a",), [1, np.nan, 3])
    with pytest.raises(InputError, match="inverse_weights"):
        Experiment("e", [0, 1, 2], ("a",), [1, 2, 3], inverse_weights=[0.0])
    with pytest.raises(InputError, match="unique"):
        Observations([Experiment("e", [0, 1], "a", [1, 2])] * 2)


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (2.0, 1.0), (0.0, np.inf)])
def test_bad_bounds(lower, upper):
    with pytest.raises(ConfigError) as e:
        Parameter("k1", lower, upper)
    assert e.value.key == "parameters.k1" and e.value.value == (lower, upper)


def test_bad_scale_and_log_lower():
    with pytest.raises(ConfigError, match="lower bound > 0") as e:
        Parameter("C1", 0.0, 1.0, scale="log")
    assert e.value.key == "parameters.C1.lower"
    with pytest.raises(ConfigError, match="scale"):
        Parameter("C1", 0.1, 1.0, scale="ln")
    with pytest.raises(ConfigError, match="unique"):
        ParameterSpace([Parameter("a", 0, 1), Parameter("a", 0, 2)])


@pytest.mark.parametrize("target", [0.0, 1.0, 1.5, -0.1, "0.3"])
def test_bad_ess_target(target):
    with pytest.raises(ConfigError) as e:
        FilterSettings(ess_target=target)
    assert e.value.key == "ess_target" and e.value.value == target
    with pytest.raises(ConfigError):
        solve_sigma(np.arange(5.0), ess_target=target)


def test_bad_settings():
    with pytest.raises(ConfigError, match="unknown") as e:
        FilterSettings.from_dict({"num_samples": 80})
    assert e.value.key == "num_samples"
    for key, value in [("cov_scale", "min"), ("covariance_type", "banded"), ("n_samples", 1),
                       ("max_num_components", 0), ("sigma_fixed", -1.0),
                       ("initial_design", "lhs")]:
        with pytest.raises(ConfigError) as e:
            FilterSettings.from_dict({key: value})
        assert e.value.key == key and e.value.value == value
    with pytest.raises(InputError, match="positive integer"):
        initial_samples(toy.space(), 0, 0)


def _batch(n=6):
    theta = initial_samples(toy.space(), n, 0)
    return theta, toy.model(theta)


def test_wrong_batch_shape():
    obs = toy.observations()
    theta, sims = _batch()
    t, c = sims["toy"]
    with pytest.raises(InputError, match=r"\(N, d, T_sim\) = \(6, 2, 101\), got \(6, 101, 2\)"):
        compute_misfit(obs, {"toy": (t, c.transpose(0, 2, 1))}, 6)
    with pytest.raises(InputError, match=r"got \(5, 2, 101\)"):
        compute_misfit(obs, {"toy": (t, c[:5])}, 6)
    with pytest.raises(InputError, match="lack experiment"):
        compute_misfit(obs, {"other": (t, c)}, 6)
    with pytest.raises(InputError, match="strictly increasing"):
        compute_misfit(obs, {"toy": (t[::-1], c)}, 6)
    with pytest.raises(InputError, match="exceed the simulated range"):
        compute_misfit(obs, {"toy": (t[:50], c[..., :50])}, 6)
    s = FilterSettings(likelihood="grainlearning", n_samples=6)
    rec = start(toy.space(), s, 0)
    rec.samples = rec.samples[:, :2]
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        analyse(toy.space(), obs, s, rec, sims)


def test_nan_rows_excluded_with_warning():
    obs = toy.observations()
    s = FilterSettings(likelihood="grainlearning", n_samples=6)
    rec = start(toy.space(), s, 0)
    sims = toy.model(rec.samples)
    sims["toy"][1][[1, 4], 0, 50] = np.nan
    with pytest.warns(FailedSampleWarning, match=r"2 of 6 .* samples \[1, 4\]"):
        out = analyse(toy.space(), obs, s, rec, sims)
    assert out.weights[1] == 0 and out.weights[4] == 0
    assert np.isclose(out.weights.sum(), 1) and np.all(np.isfinite(out.weights))
    assert np.isnan(out.chi2[[1, 4]]).all() and np.isfinite(out.chi2[[0, 2, 3, 5]]).all()
    sims["toy"][1][:] = np.nan
    with pytest.raises(InputError, match="all 6 simulations failed"):
        analyse(toy.space(), obs, s, rec, sims)


def test_failed_samples_weigh_zero_when_the_tempering_stays_at_zero():
    """Under the bayesian likelihood, most of an iteration failing keeps beta at 0 (the ESS of
    the rest is below target); the failed samples must still weigh exactly 0 (0 * -inf is NaN,
    which once emptied every weighted quantile)."""
    y = toy.curves(toy.TRUTH[None], toy.OBS_TIMES)[0, 0]
    obs = Observations([Experiment("toy", toy.OBS_TIMES, ("length_m",), y,
                                   noise={"kind": "estimated", "scale": 0.05})])
    s = FilterSettings(n_samples=20, ess_target=0.5)
    rec = start(toy.space(), s, 0)
    sims = {"toy": (toy.SIM_TIMES, toy.curves(rec.samples, toy.SIM_TIMES)[:, :1])}
    failed = np.arange(20) % 4 != 0  # three in four fail
    sims["toy"][1][failed, 0, 10] = np.nan
    with pytest.warns(FailedSampleWarning):
        out = analyse(toy.space(), obs, s, rec, sims)
    assert out.beta == 0.0
    assert np.all(out.weights[failed] == 0) and np.all(np.isfinite(out.weights))
    assert np.allclose(out.weights[~failed], 1.0 / (~failed).sum())
    assert np.all(np.isfinite(out.posterior.q50))


def test_per_step_zero_observation_is_floored():
    with pytest.warns(UserWarning, match="floored"):
        v = unit_variances([[0.0, 1.0, 2.0]], cov_scale="per_step")
    assert np.all(v > 0) and v[0, 0] == pytest.approx((1e-3 * 2.0) ** 2)
    with pytest.raises(InputError, match="identically 0"):
        unit_variances([[0.0, 0.0]])


def test_interpolation_onto_experiment_times():
    st = np.array([0.0, 1.0, 3.0])
    c = np.array([[[0.0, 2.0, 6.0]]])
    np.testing.assert_allclose(interpolate_curves(st, c, [0.0, 0.5, 2.0, 3.0]),
                               [[[0.0, 1.0, 4.0, 6.0]]])
    theta, sims = _batch()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean batch emits no warning
        m = compute_misfit(toy.observations(), sims, 6)
    assert m.n_data == 50 and np.all(np.isfinite(m.chi2))


def test_incomplete_history_refused():
    from sintercal.calibration import IterativeFilter
    f = IterativeFilter(toy.space(), toy.observations(), {"likelihood": "grainlearning", "n_samples": 12}, seed=0)
    recs = f.run(toy.model, 3)
    s = FilterSettings(likelihood="grainlearning", n_samples=12)
    with pytest.raises(InputError, match=r"0\.\.2 as history, got \[0\]"):
        analyse(toy.space(), toy.observations(), s, recs[3], toy.model(recs[3].samples),
                history=[recs[0]])


def test_experiments_calibrated_jointly_add():
    """Two experiments with their own times and weights: misfits (log-likelihoods) add."""
    theta, sims = _batch()
    e1 = toy.observations()["toy"]
    e2 = Experiment("toy_late", np.linspace(5.0, 9.0, 9), ("length_m", "temperature_K"),
                    e1.values[:, -9:], inverse_weights=[3.0, 1.0])
    both = {"toy": sims["toy"], "toy_late": sims["toy"]}
    m12 = compute_misfit(Observations([e1, e2]), both, 6)
    m1 = compute_misfit(Observations(e1), both, 6)
    m2 = compute_misfit(Observations(e2), both, 6)
    np.testing.assert_allclose(m12.chi2, m1.chi2 + m2.chi2, rtol=1e-13)
    assert m12.n_data == m1.n_data + m2.n_data == 68
    np.testing.assert_allclose(m12.log_likelihood(0.01),
                               m1.log_likelihood(0.01) + m2.log_likelihood(0.01), rtol=1e-12)


def test_a_case_filter_block_overrides_the_workflow_filter_and_names_its_key(repo_root):
    """A case's own ``filter:`` replaces the workflow's settings for that case only; a bad key or
    value in it is blamed on the case file and ``filter.<key>``."""
    from dataclasses import replace

    from sintercal.config import load_case
    from sintercal.problem import settings_from_config

    plain = replace(load_case(repo_root / "config/cases/ps_e19.yaml"), source_file="cases/x.yaml")
    assert plain.likelihood == "bayesian" and plain.filter is None
    case = replace(plain, filter={"n_samples": 400, "max_num_components": 4})
    s = settings_from_config({"n_samples": 80, "ess_target": 0.3}, case)
    assert (s.n_samples, s.max_num_components, s.ess_target) == (400, 4, 0.3)
    assert settings_from_config({"n_samples": 80}, plain).n_samples == 80
    with pytest.raises(ConfigError, match=r"cases/x.yaml, key 'filter.n_sample'"):
        settings_from_config({"n_samples": 80}, replace(case, filter={"n_sample": 400}))
    with pytest.raises(ConfigError, match=r"cases/x.yaml, key 'filter.n_samples', value 1"):
        settings_from_config({"n_samples": 80}, replace(case, filter={"n_samples": 1}))
    # a bad workflow value is not blamed on the case
    with pytest.raises(ConfigError) as err:
        settings_from_config({"n_samples": 1}, plain)
    assert "cases/x.yaml" not in str(err.value)
