"""Pointwise log-likelihood terms add up to each series' (and group's) log-likelihood."""

import numpy as np
import pytest

from sintercal.calibration import Experiment, NoiseModel, Observations
from sintercal.calibration.likelihood import compute_log_likelihood
from sintercal.calibration.pointwise import observations_pointwise, pointwise_log_likelihood

RNG = np.random.default_rng(7)
TIMES = np.sort(RNG.uniform(0.0, 2.0, 60))
RESIDUALS = RNG.normal(0.0, 0.3, (5, TIMES.size)) + np.sin(3 * TIMES)[None]

MODELS = {
    "fixed": NoiseModel("fixed", sigma=0.4),
    "fixed_ar1": NoiseModel("fixed", sigma=0.4, correlation="ar1", correlation_time_s=0.1),
    "fixed_ar1_breaks": NoiseModel("fixed", sigma=0.4, correlation="ar1", correlation_time_s=0.1,
                                   correlation_breaks_s=(0.5, 1.2)),
    "estimated": NoiseModel("estimated", scale=0.2, shape=1.5),
    "estimated_ar1": NoiseModel("estimated", scale=0.2, shape=1.0, correlation="ar1",
                                correlation_time_s=0.3, correlation_breaks_s=(1.0,)),
    "fixed_matern32": NoiseModel("fixed", sigma=0.4, correlation="matern32", correlation_time_s=0.2),
    "estimated_matern32_breaks": NoiseModel("estimated", scale=0.2, shape=1.0, correlation="matern32",
                                            correlation_time_s=0.3, correlation_breaks_s=(1.0,)),
}


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_terms_sum_to_the_series_log_likelihood(kind):
    noise = MODELS[kind]
    terms = pointwise_log_likelihood(noise, RESIDUALS, TIMES)
    assert terms.shape == RESIDUALS.shape
    np.testing.assert_allclose(terms.sum(axis=1), noise.log_likelihood(RESIDUALS, TIMES),
                               rtol=0, atol=1e-10)


def test_fixed_independent_terms_are_gaussian_densities():
    from scipy.stats import norm

    terms = pointwise_log_likelihood(MODELS["fixed"], RESIDUALS, TIMES)
    np.testing.assert_allclose(terms, norm.logpdf(RESIDUALS, scale=0.4), rtol=1e-13)


def test_estimated_sigma_first_term_is_the_prior_predictive_student_t():
    from scipy.stats import t as student

    noise = MODELS["estimated"]  # sigma^2 ~ InvGamma(a, a scale^2): t with 2a dof, scale `scale`
    terms = pointwise_log_likelihood(noise, RESIDUALS, TIMES)
    np.testing.assert_allclose(terms[:, 0], student.logpdf(RESIDUALS[:, 0], df=3.0, scale=0.2),
                               rtol=1e-12)


def test_group_terms_sum_to_the_joint_likelihood_and_copies_get_none():
    shared = dict(kind="estimated", scale=0.5, shape=1.0, group="camera")
    t1, t2 = np.linspace(0, 1, 30), np.linspace(0, 1, 20)
    obs = Observations([
        Experiment("a.neck_ratio", t1, ("neck_ratio",), np.cos(t1), noise=NoiseModel(**shared)),
        Experiment("b.neck_ratio", t2, ("neck_ratio",), np.sin(t2), noise=NoiseModel(**shared)),
        Experiment("c.temperature_K", t1, ("temperature_K",), 300 + t1,
                   noise={"kind": "fixed", "sigma": 0.7, "correlation": "ar1",
                          "correlation_time_s": 0.05}),
        Experiment("d.neck_ratio", t1, ("neck_ratio",), np.cos(t1),
                   noise=NoiseModel(**shared, one_curve=False)),
    ])
    sims = {e.name: (e.times, (e.values[None] + RNG.normal(0, 0.3, (4, 1, e.n_times))))
            for e in obs}
    terms = observations_pointwise(obs, sims)
    assert [terms[k].shape for k in terms] == [(4, 30), (4, 20), (4, 30), (4, 30)]
    total = sum(t.sum(axis=1) for t in terms.values())
    np.testing.assert_allclose(total, compute_log_likelihood(obs, sims, 4), rtol=0, atol=1e-10)

    copies = dict(kind="estimated", scale=0.5, shape=1.0, group="curve", one_curve=True)
    one = Observations([Experiment(n, t1, ("temperature_K",), 300 + t1, noise=NoiseModel(**copies))
                        for n in ("e19.temperature_K", "e21.temperature_K")])
    sims = {e.name: (t1, 300 + t1 + RNG.normal(0, 1.0, (3, 1, t1.size))) for e in one}
    terms = observations_pointwise(one, sims)
    assert list(terms) == ["e19.temperature_K"]  # the copy adds nothing to the likelihood
    np.testing.assert_allclose(terms["e19.temperature_K"].sum(axis=1),
                               compute_log_likelihood(one, sims, 3), rtol=0, atol=1e-10)


@pytest.mark.parametrize("correlation", ["ar1", "matern32"])
def test_a_grid_groups_terms_sum_to_the_grid_average_of_the_joint_likelihood(correlation):
    """A noise group with a grid of correlation times: the chain rule of the grid mixture over the
    group's members in order adds up to the likelihood the filter weights (the grid average of
    each time's joint likelihood), draw by draw, with one term per measured point."""
    grid = dict(kind="estimated", scale=0.02, shape=1.0, group="necks", correlation=correlation,
                correlation_time_s=[0.0, 0.05, 0.3])
    t1, t2 = np.linspace(0, 1, 25), np.linspace(0.1, 0.9, 17)
    obs = Observations([
        Experiment("a.neck_ratio", t1, ("neck_ratio",), np.cos(t1), noise=NoiseModel(**grid)),
        Experiment("b.neck_ratio", t2, ("neck_ratio",), np.sin(t2), noise=NoiseModel(**grid))])
    smooth = {e.name: 0.03 * np.sin(5 * e.times + k) for k, e in enumerate(obs)}  # a shaped misfit
    sims = {e.name: (e.times, e.values[None] + smooth[e.name][None, None] * RNG.uniform(0.5, 2, (5, 1, 1)))
            for e in obs}
    terms = observations_pointwise(obs, sims)
    assert [terms[k].shape for k in terms] == [(5, 25), (5, 17)]
    total = terms["a.neck_ratio"].sum(axis=1) + terms["b.neck_ratio"].sum(axis=1)
    np.testing.assert_allclose(total, compute_log_likelihood(obs, sims, 5), rtol=0, atol=1e-9)
