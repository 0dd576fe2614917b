"""Partial pooling: the effects' hierarchical prior, the filter on a model with a known posterior,
and the pooled cases' wiring into the engine (an effect is the shared parameter scaled)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate
from scipy.stats import norm

from sintercal.calibration import IterativeFilter, ParameterSpace
from sintercal.calibration.population import PopulationPrior
from sintercal.config import Parameter, Population, load_case
from sintercal.config.case_types import Spread
from sintercal.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parent / "data" / "calibration"))
import hierarchical  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
POOLED = REPO / "config" / "cases" / "pa12_isothermal_pooled.yaml"


@pytest.mark.parametrize("tau", [0.01, 0.3, 1.0, 1.9])
def test_effect_prior_is_a_normalised_truncated_normal(tau):
    """Over the unit coordinate of its box, the effect's density integrates to 1 for every
    spread (so the evidence stays exact), and it is N(0, tau^2) inside the box."""
    prior = PopulationPrior("tau", ("u",), bound=2.5)
    def density_unit(x):  # x: the unit coordinate of u on (-2.5, 2.5)
        u = -2.5 + 5.0 * x
        return np.exp(prior.log_density(np.array([tau]), np.array([[u]])))[0]
    total, _ = integrate.quad(density_unit, 0.0, 1.0, points=[0.5], limit=200, epsabs=1e-12)
    assert total == pytest.approx(1.0, abs=1e-8)
    u = 0.37 * tau
    mass = norm.cdf(2.5 / tau) - norm.cdf(-2.5 / tau)
    expected = np.log(5.0 * norm.pdf(u, scale=tau) / mass)
    assert prior.log_density(np.array([tau]), np.array([[u]]))[0] == pytest.approx(expected, rel=1e-12)


def test_space_prior_adds_the_population_and_keeps_the_box():
    space = ParameterSpace([{"name": "mu", "lower": -1.0, "upper": 1.0},
                            {"name": "tau", "lower": 0.0, "upper": 1.0},
                            {"name": "u_a", "lower": -4.0, "upper": 4.0},
                            {"name": "u_b", "lower": -4.0, "upper": 4.0}],
                           population={"spread": "tau", "effects": ["u_a", "u_b"], "bound": 4.0})
    theta = np.array([[0.2, 0.5, 0.1, -0.3], [0.2, 0.5, 0.1, -4.5], [1.5, 0.5, 0.0, 0.0]])
    lp = space.log_prior(theta)
    expected = sum(np.log(8.0 * norm.pdf(u, scale=0.5) / (1 - 2 * norm.cdf(-8.0))) for u in (0.1, -0.3))
    assert lp[0] == pytest.approx(expected, rel=1e-12)
    assert np.isneginf(lp[1]) and np.isneginf(lp[2])  # outside an effect's and mu's box
    again = ParameterSpace.from_dict(space.to_dict())
    assert np.array_equal(again.log_prior(theta), lp)
    with pytest.raises(ConfigError, match="effect's box"):
        ParameterSpace([{"name": "tau", "lower": 0.0, "upper": 1.0},
                        {"name": "u", "lower": -3.0, "upper": 4.0}],
                       population={"spread": "tau", "effects": ["u"], "bound": 4.0})


def test_the_prior_as_first_design_is_drawn_weighted_stored_and_keyed_as_such(tmp_path):
    """first_design: prior draws iteration 0 from the population prior and records the prior as
    its proposal (PRIOR_DESIGN; the pooled mixture then bounds prior/q_mix by N_tot/N_0); the
    store reads it back as such, and only such runs get a key entry of their own."""
    from sintercal.calibration.filter import start
    from sintercal.calibration.posterior import log_mixture_density
    from sintercal.calibration.proposal import PRIOR_DESIGN
    from sintercal.calibration.settings import FilterSettings
    from sintercal.calibration.store import DirectoryStore, run_metadata

    space = ParameterSpace([{"name": "mu", "lower": -1.0, "upper": 1.0},
                            {"name": "tau", "lower": 0.0, "upper": 1.0},
                            {"name": "u_a", "lower": -4.0, "upper": 4.0}],
                           population={"spread": "tau", "effects": ["u_a"], "bound": 4.0})
    prior = FilterSettings(n_samples=400, first_design="prior")
    rec = start(space, prior, seed=2)
    assert rec.proposal is PRIOR_DESIGN and np.array_equal(rec.log_proposal, space.log_prior(rec.samples))
    assert np.all(np.abs(rec.samples[:, 2]) < 4.0 * rec.samples[:, 1] + 1e-12)  # within 4 spreads
    log_base = space.log_prior(rec.samples) - log_mixture_density(space, [rec.samples], [rec.proposal])
    assert np.allclose(log_base, 0.0)  # equal weights at beta = 0
    uniform = start(space, FilterSettings(n_samples=400), seed=2)
    assert uniform.proposal is None and not np.any(uniform.log_proposal)
    assert np.abs(uniform.samples[:, 2]).max() > 3.0  # the box's design reaches its edges
    store = DirectoryStore(tmp_path / "s")
    store.write(rec, space)
    assert store.read()[0].proposal is PRIOR_DESIGN
    assert "first_design" not in FilterSettings().to_dict()
    assert run_metadata(space, _one_series(), prior, 0)["first_design"] == "population_prior"
    assert "first_design" not in run_metadata(space, _one_series(), FilterSettings(), 0)


def _one_series():
    from sintercal.calibration import Experiment, Observations

    return Observations([Experiment("e", np.array([0.0, 1.0]), ("y",), np.array([0.0, 1.0]),
                                    noise={"kind": "fixed", "sigma": 0.1})])


def test_population_quantiles_turn_a_uniform_design_into_a_draw_of_the_prior():
    """The prior transform of the nested-sampling reference: rows uniform on the box get effects
    N(0, tau^2) given each row's spread (the probability integral transform under the truncated
    normal is uniform by a KS test, the truncation respected), the other coordinates untouched."""
    from scipy.stats import kstest

    from sintercal.calibration.space import initial_samples, population_quantiles

    space = ParameterSpace([{"name": "mu", "lower": -1.0, "upper": 1.0},
                            {"name": "tau", "lower": 0.0, "upper": 1.0},
                            {"name": "u_a", "lower": -1.5, "upper": 1.5},
                            {"name": "u_b", "lower": -1.5, "upper": 1.5}],
                           population={"spread": "tau", "effects": ["u_a", "u_b"], "bound": 1.5})
    uniform = initial_samples(space, 2000, 3)
    theta = population_quantiles(space, uniform)
    assert np.all(space.inside(theta))
    assert np.array_equal(theta[:, :2], uniform[:, :2])
    tau = theta[:, 1]
    for j in (2, 3):
        mass = 1.0 - 2.0 * norm.cdf(-1.5 / tau)
        pit = (norm.cdf(theta[:, j] / tau) - norm.cdf(-1.5 / tau)) / mass
        assert kstest(pit, "uniform").pvalue > 0.01
        assert kstest(uniform[:, j], "uniform", args=(-1.5, 3.0)).pvalue > 0.01  # the filter's design


@pytest.mark.slow
@pytest.mark.parametrize("centred", [False, True])
def test_pooled_filter_recovers_the_exact_hierarchical_posterior(centred):
    """The filter sampling the effects beside (mu, tau) reaches the posterior of the hierarchical
    model: the means of mu, tau and each effect (shrunk towards mu) agree with the quadrature
    within 3 Monte-Carlo standard errors. Centred (the groups' mean m and effects summing to
    zero, the population mean integrated out): the means of m, tau and every centred effect, and
    the evidence -- the same model with mu flat -- within 3 of its stated errors. (The evidence
    of the plain form: benchmarks/evidence_error.py.)"""
    space, obs, model, truth = hierarchical.problem(centred=centred)
    f = IterativeFilter(space, obs, {"n_samples": 300, "max_num_components": 2,
                                     "posterior_ess": 600}, seed=1)
    recs = f.run(model, 60)
    last = [r for r in recs if r.analysed][-1]
    assert last.converged and last.beta == 1.0
    post = last.posterior
    expect = np.array([truth["m" if centred else "mu"], truth["tau"], *truth["effects"]])
    assert np.all(post.mean_se < 0.05), post.mean_se
    assert np.all(np.abs(post.mean - expect) < 3 * post.mean_se), (post.mean, expect, post.mean_se)
    if centred:
        assert abs(last.log_evidence - truth["log_z"]) < 3 * last.log_evidence_se, (
            last.log_evidence, truth["log_z"], last.log_evidence_se)


def _case_layout(tmp_path) -> Path:
    """An empty ``config/cases`` in a copy of the repository's layout (materials, data linked)."""
    cases = tmp_path / "config" / "cases"
    cases.mkdir(parents=True)
    (tmp_path / "config" / "materials").symlink_to(REPO / "config" / "materials")
    (tmp_path / "data").symlink_to(REPO / "data")
    return cases


def _edited_pooled(tmp_path, edit) -> Path:
    """The pooled PA12 case file with ``edit(text)`` applied, in a copy of the repository's
    layout."""
    path = _case_layout(tmp_path) / POOLED.name
    path.write_text(edit(POOLED.read_text()))
    return path


# ------------------------------------------------------------------- centred effects


def _centred_space(n=3, bound=2.5, tau_max=0.6):
    names = [f"u_{i}" for i in range(n)]
    return ParameterSpace([{"name": "mu", "lower": -1.0, "upper": 1.0},
                           {"name": "tau", "lower": 0.0, "upper": tau_max},
                           *({"name": e, "lower": -b, "upper": b}
                             for e, b in zip(names, [bound] * (n - 1) + [(n - 1) * bound]))],
                          population={"spread": "tau", "effects": names, "bound": bound,
                                      "derived": names[-1]})


@pytest.mark.parametrize("tau", [0.1, 0.3, 0.55])
def test_centred_effects_have_the_prior_of_iid_normals_less_their_mean(tau):
    """Centred effects of three pairs: the two free ones carry the density of the sum-to-zero
    normal N(0, tau^2 (I - 1 1^T / 3)) in their unit coordinates; it integrates to 1 over their
    box less the mass outside it (below 2 (n - 1) Phi(-U / tau)); a row whose derived effect is
    not minus the others' sum has no prior; the derived one is set from the free ones."""
    from scipy.stats import multivariate_normal

    space, bound = _centred_space(), 2.5
    rng = np.random.default_rng(0)
    free = rng.uniform(-1.0, 1.0, (50, 2))
    theta = space.complete(np.column_stack([np.zeros(50), np.full(50, tau), free, np.zeros(50)]))
    assert np.allclose(theta[:, 4], -free.sum(axis=1))
    cov = tau ** 2 * (np.eye(2) - np.full((2, 2), 1.0 / 3.0))
    expect = multivariate_normal(np.zeros(2), cov).logpdf(free) + 2.0 * np.log(2.0 * bound)
    assert np.allclose(space.log_prior(theta), expect, rtol=0, atol=1e-10)
    broken = theta.copy()
    broken[:, 4] += 0.01
    assert np.all(space.log_prior(broken) == -np.inf)

    def density(a, b):  # unit coordinates of the two free effects
        row = space.complete(np.array([[0.0, tau, -bound + 2 * bound * a, -bound + 2 * bound * b, 0.0]]))
        return float(np.exp(space.log_prior(row)[0]))

    mass, err = integrate.dblquad(lambda b, a: density(a, b), 0.0, 1.0, 0.0, 1.0, epsabs=1e-8)
    assert 1.0 - 4.0 * norm.cdf(-bound / tau) - 1e-7 <= mass <= 1.0 + 1e-7, (mass, err)


def test_centred_space_samples_the_free_parameters_only():
    """The normalised coordinates and the proposal have one dimension fewer than theta; every
    draw (the first design, the mixture's, the prior's) carries the derived effect as minus the
    others' sum; the prior's draw weighs 0 where it leaves the box, never NaN."""
    from sintercal.calibration.proposal import PRIOR_DESIGN, log_proposal_density
    from sintercal.calibration.space import initial_samples, population_quantiles

    space = _centred_space(n=4)
    assert (space.dim, space.sampled_dim) == (6, 5)
    theta = initial_samples(space, 64, seed=1)
    assert np.allclose(theta[:, 5], -theta[:, 2:5].sum(axis=1))
    z = space.to_normalized(theta)
    assert z.shape == (64, 5)
    assert np.allclose(space.from_normalized(z), theta, rtol=1e-12, atol=1e-12)
    drawn = population_quantiles(space, theta)
    assert np.allclose(drawn[:, 5], -drawn[:, 2:5].sum(axis=1))
    log_q = log_proposal_density(space, PRIOR_DESIGN, drawn)
    assert np.all(np.isfinite(log_q))
    assert np.allclose(log_q[space.inside(drawn)], space.log_prior(drawn)[space.inside(drawn)])


def test_centred_prior_draw_is_the_sum_to_zero_normal():
    """population_quantiles with centred effects turns uniform coordinates into the free effects
    of i.i.d. N(0, tau^2) draws less their mean: variance tau^2 (1 - 1/n) each, covariance
    -tau^2 / n, the derived one as the others."""
    space = _centred_space(n=4, bound=4.0, tau_max=1.0)
    rng = np.random.default_rng(5)
    m = 20000
    unit = np.column_stack([rng.uniform(size=m), np.full(m, 0.5), rng.uniform(size=(m, 4))])
    theta = space.from_unit(unit)
    tau = theta[0, 1]
    from sintercal.calibration.space import population_quantiles

    u = population_quantiles(space, theta)[:, 2:]
    cov = np.cov(u.T) / tau ** 2
    expect = np.eye(4) - np.full((4, 4), 0.25)
    assert np.allclose(cov, expect, atol=0.03), cov


def test_a_new_pair_about_the_pairs_mean_spreads_as_tau_times_sqrt_one_plus_one_over_n():
    """Given the calibrated pairs, the population mean lies N(0, tau^2 / n) from their mean: a
    new pair's effect about a centred shared value has variance tau^2 (1 + 1/n)."""
    prior = PopulationPrior("tau", ("a", "b", "c", "d"), bound=4.0, derived="d")
    u = prior.draw_new(np.full(200000, 0.5), np.random.default_rng(2))
    assert np.std(u) == pytest.approx(0.5 * np.sqrt(1.25), rel=0.01)
    plain = PopulationPrior("tau", ("a", "b", "c", "d"), bound=4.0)
    assert np.std(plain.draw_new(np.full(200000, 0.5), np.random.default_rng(2))) == pytest.approx(0.5, rel=0.01)


def test_a_new_pairs_range_in_parameters_vs_energy_widens_by_sqrt_one_plus_one_over_n(tmp_path):
    """parameters_vs_energy's population row (a new pair's 90 % range at the medians): the
    shared median times exp(+-1.645 tau), and tau sqrt(1 + 1/n) when the effects are centred
    on the n pairs' mean (the PS pooled case, shipped centred about its trend, and a free copy;
    at the reference energy the pairs' line adds no spread of its own slope)."""
    from sintercal.io.tables import Z90, parameters_vs_energy

    cases = _case_layout(tmp_path)
    for name in ("ps_joint.yaml", "ps_joint_kinetic.yaml", "ps_joint_kinetic_pooled.yaml"):
        (cases / name).write_text((REPO / "config" / "cases" / name).read_text())
    centred = load_case(cases / "ps_joint_kinetic_pooled.yaml")
    path = cases / "ps_joint_kinetic_pooled.yaml"
    path.write_text(path.read_text().replace("  centred: true\n", ""))
    free = load_case(path)
    assert centred.population.centred and not free.population.centred
    table5 = pd.DataFrame([
        {"material": "ps", "case": "ps_joint_kinetic_pooled", "parameter": "viscosity", "unit": "Pa s",
         "energy_uJ": np.nan, "q05": 1.0, "q50": 2.0, "q95": 3.0},
        {"material": "ps", "case": "ps_joint_kinetic_pooled", "parameter": "viscosity_spread", "unit": "-",
         "energy_uJ": np.nan, "q05": 0.2, "q50": 0.5, "q95": 0.9}])
    for case, tau in ((free, 0.5), (centred, 0.5 * np.sqrt(1.0 + 1.0 / 5.0))):
        rows = parameters_vs_energy(table5, {"ps_joint_kinetic_pooled": case})
        row = rows[rows["kind"] == "population"].iloc[0]
        assert (row.q05, row.q95) == pytest.approx((2.0 * np.exp(-Z90 * tau), 2.0 * np.exp(Z90 * tau)), rel=1e-12)


# ------------------------------------------------------- centred effects about a trend


class _Recorder:
    """Stands in for a case's engine model: returns the rows it was asked to run."""

    def __init__(self, case):
        self.case = case

    def runs(self, theta):
        return theta


#: filter settings of the exact-posterior test with a trend (its tau has a long upper tail)
SETTINGS_WITH_TREND = {"n_samples": 600, "max_num_components": 3, "posterior_ess": 2000}
#: relative covariates of five pairs (the PS energies 19 ... 27 uJ about their mean)
X5 = (np.array([19.0, 21.0, 23.0, 25.0, 27.0]) - 23.0) / 23.0


def _trend_space(bound=4.0, tau_max=1.0):
    from sintercal.centring import derived_bounds

    names = [f"u_{i}" for i in range(5)]
    reach = [bound] * 3 + list(derived_bounds(bound, 5, X5))
    return ParameterSpace([{"name": "mu", "lower": -1.0, "upper": 1.0},
                           {"name": "tau", "lower": 0.0, "upper": tau_max},
                           *({"name": e, "lower": -b, "upper": b} for e, b in zip(names, reach)),
                           {"name": "b", "lower": -3.0, "upper": 3.0}],
                          population={"spread": "tau", "effects": names, "bound": bound, "derived": names[-1],
                                      "derived_trend": names[-2], "covariate": X5.tolist()})


def _residual_projection(x):
    """I - H of the least-squares line through (x_i, .): what the residuals of i.i.d. draws keep."""
    design = np.c_[np.ones_like(x), x]
    return np.eye(len(x)) - design @ np.linalg.inv(design.T @ design) @ design.T


@pytest.mark.parametrize("tau", [0.1, 0.4, 0.9])
def test_effects_about_a_trend_have_the_prior_of_residuals_about_the_pairs_own_line(tau):
    """Centred about a trend: the two derived effects make the five sum to zero and orthogonal to
    the covariate; the three free ones carry the density of the residuals of i.i.d. N(0, tau^2)
    draws about their least-squares line, N(0, tau^2 (I - H)) restricted to the free block, in
    their unit coordinates; a row that breaks either constraint has no prior."""
    from scipy.stats import multivariate_normal

    space, bound = _trend_space(), 4.0
    assert (space.dim, space.sampled_dim) == (8, 6)
    rng = np.random.default_rng(3)
    free = rng.uniform(-1.0, 1.0, (40, 3))
    theta = space.complete(np.column_stack([np.zeros(40), np.full(40, tau), free, np.zeros((40, 2)),
                                            rng.uniform(-1, 1, 40)]))
    u = theta[:, 2:7]
    assert np.allclose(u.sum(axis=1), 0.0, atol=1e-14) and np.allclose(u @ X5, 0.0, atol=1e-14)
    cov = tau ** 2 * _residual_projection(X5)[:3, :3]
    expect = multivariate_normal(np.zeros(3), cov).logpdf(free) + 3.0 * np.log(2.0 * bound)
    assert np.allclose(space.log_prior(theta), expect, rtol=0, atol=1e-10)
    for column in (5, 6):  # either derived effect off its constraint
        broken = theta.copy()
        broken[:, column] += 0.01
        assert np.all(space.log_prior(broken) == -np.inf)


def test_the_prior_draw_about_a_trend_is_the_residual_normal_and_stays_in_the_derived_boxes():
    """population_quantiles about a trend: all five effects spread as tau^2 (I - H), the free
    ones as the first design's draw, the derived ones set from them; the derived boxes hold every
    combination of free effects inside (-U, U) (their corners reach the bounds exactly)."""
    from sintercal.calibration.space import population_quantiles

    space = _trend_space()
    rng = np.random.default_rng(8)
    m = 40000
    unit = np.column_stack([rng.uniform(size=m), np.full(m, 0.5), rng.uniform(size=(m, 6))])
    theta = space.from_unit(unit)
    tau = theta[0, 1]
    u = population_quantiles(space, theta)[:, 2:7]
    assert np.allclose(np.cov(u.T) / tau ** 2, _residual_projection(X5), atol=0.02)
    corners = np.array(np.meshgrid(*[[-4.0, 4.0]] * 3)).reshape(3, -1).T
    rows = space.complete(np.column_stack([np.zeros(8), np.full(8, 0.5), corners, np.zeros((8, 3))]))
    reach = np.abs(rows[:, 5:7]).max(axis=0)
    assert np.allclose(reach, space.upper[5:7], rtol=1e-12)


@pytest.mark.parametrize("x_new", [0.0, 0.1, 0.3])
def test_a_new_pair_about_the_pairs_line_spreads_as_the_line_predicts(x_new):
    """Given five pairs at X5 with effects N(0, tau^2) about any line, a sixth pair at x_new lies
    about the five's least-squares line with the prediction variance tau^2 (1 + 1/n + x^2/sum x^2)
    (simulated here from the generative model, not from the formula): the population's draw of a
    new effect about the centred line has that spread."""
    rng = np.random.default_rng(11)
    tau, m = 0.5, 200000
    line = np.c_[np.ones(5), X5]
    pairs = 0.7 - 2.0 * X5 + tau * rng.standard_normal((m, 5))
    coef = np.linalg.lstsq(line, pairs.T, rcond=None)[0]
    new = 0.7 - 2.0 * x_new + tau * rng.standard_normal(m)
    simulated = np.std(new - (coef[0] + coef[1] * x_new))
    prior = PopulationPrior("tau", tuple("abcde"), bound=4.0, derived="e", derived_trend="d", covariate=X5)
    drawn = np.std(prior.draw_new(np.full(m, tau), np.random.default_rng(2), x_new))
    assert drawn == pytest.approx(simulated, rel=0.01)
    assert drawn > tau * np.sqrt(1.2) * (1.0 - 0.01)


def test_the_ps_pooled_case_is_centred_about_its_energy_trend():
    """ps_joint_kinetic_pooled: the 25 and 27 uJ effects are derived (boxes 9 U and 6 U, what three
    free effects in (-U, U) reach at x = (-2, -1, 0, 1, 2)/23), every draw's effects sum to zero
    and are orthogonal to the relative energies, and the engine shifts a pair by its effect plus
    the slope times its energy as before."""
    from sintercal.engine.scene import model_values
    from sintercal.problem import space_from_case

    case = load_case(REPO / "config" / "cases" / "ps_joint_kinetic_pooled.yaml")
    pop = case.population
    assert pop.centred and (pop.derived_trend, pop.derived) == (pop.effects["ps_e25"], pop.effects["ps_e27"])
    box = {p.name: p.upper for p in case.parameters}
    assert box[pop.derived_trend] == pytest.approx(9 * pop.bound) and box[pop.derived] == pytest.approx(6 * pop.bound)
    assert box[pop.effects["ps_e19"]] == pop.bound
    space = space_from_case(case)
    assert space.sampled_dim == space.dim - 2
    theta = space.from_unit(np.random.default_rng(1).uniform(0.2, 0.8, (20, space.dim)))
    u = theta[:, [space.names.index(e) for e in pop.effects.values()]]
    x = np.array([pop.covariate_values[e] for e in pop.effects])
    assert np.allclose(x, X5, rtol=1e-12)
    assert np.allclose(u.sum(axis=1), 0.0, atol=1e-12) and np.allclose(u @ x, 0.0, atol=1e-12)
    values = dict(zip(space.names, theta[0]))
    shifted = model_values(case, values, "ps_e27")["viscosity"]
    expect = values["viscosity"] * np.exp(values[pop.derived] + values["viscosity_slope"] * x[-1])
    assert shifted == pytest.approx(expect, rel=1e-12)


def test_a_held_out_pair_beyond_the_trend_gets_the_wider_spread_of_the_line_at_its_energy():
    """Left out, 19 uJ lies at x = -5/24 from the mean of 21 ... 27 uJ (x_i = -3, -1, 1, 3 / 24): its
    new effect about the four pairs' line spreads as tau sqrt(1 + 1/4 + 25/20), against
    tau sqrt(1 + 1/4) at the mean energy."""
    from sintercal.predictive import holdout_case, posterior_runs

    case = load_case(REPO / "config" / "cases" / "ps_joint_kinetic_pooled_without_e19.yaml")
    predict = holdout_case(case)

    k = len(case.parameters)
    spread = [p.name for p in case.parameters].index("viscosity_spread")
    theta = np.zeros((4000, k))
    theta[:, spread] = 0.4
    rows, _ = posterior_runs(_Recorder(predict), theta, np.ones(4000), np.arange(4000.0), 4000, seed=4,
                             new_pair="ps_e19")
    assert predict.population.covariate_values["ps_e19"] == pytest.approx(-5.0 / 24.0, rel=1e-12)
    assert np.std(rows[1:, -1]) == pytest.approx(0.4 * np.sqrt(2.5), rel=0.03)


def test_pooled_filter_about_a_trend_recovers_the_exact_line_and_effects():
    """Six groups about a line in a covariate, the effects centred about the groups' own
    least-squares line (the last two derived): the filter reaches beta = 1, and the means of the
    line's intercept and slope and of every effect agree with the exact posterior (a
    three-dimensional quadrature with the effects integrated out) within 3 Monte-Carlo errors.
    Not asserted: tau and the evidence, whose long upper tail in tau (four residual degrees of
    freedom) the proposals under-reach at these settings (docs/verification.md, "Pairs that
    differ"); the prior density that the evidence rests on is checked exactly above."""
    space, obs, model, truth = hierarchical.problem_with_trend(centred=True)
    assert space.sampled_dim == space.dim - 2
    # the quadrature's tau against the one-dimensional marginal (the line integrated out exactly)
    tau, density = hierarchical.tau_marginal_with_trend()
    assert abs(tau @ density - truth["tau"]) < 1e-4
    recs = IterativeFilter(space, obs, SETTINGS_WITH_TREND, seed=1).run(model, 80)
    last = [r for r in recs if r.analysed][-1]
    assert last.converged and last.beta == 1.0
    post = last.posterior
    expect = np.array([truth["m"], truth["tau"], *truth["effects"], truth["b"]])
    line_and_effects = [j for j, n in enumerate(space.names) if n != "tau"]
    err = np.abs(post.mean - expect)[line_and_effects]
    assert np.all(err < 3 * post.mean_se[line_and_effects]), err / post.mean_se[line_and_effects]


# ------------------------------------------------------------------------- the pooled cases

def test_pooled_case_adds_a_spread_and_one_effect_per_experiment():
    case = load_case(POOLED)
    pop = case.population
    names = [p.name for p in case.parameters]
    assert names[:3] == ["fluidity", "separation_distance", "sinter_adhesion_ratio"]
    assert pop.spread_name == "fluidity_spread" and names[3] == "fluidity_spread"
    assert list(pop.effects) == [e.name for e in case.experiments]
    assert names[4:] == list(pop.effects.values())
    assert pop.bound == 4.0 * pop.spread.upper
    from sintercal.problem import space_from_case
    space = space_from_case(case)
    assert space.population.spread == "fluidity_spread" and space.population.bound == pop.bound


def test_a_centred_case_derives_its_last_pairs_effect_and_samples_the_others():
    """population.centred (the shipped PA12 replicates): the last experiment's effect has the box
    (n - 1) U and is no sampled coordinate; the space's prior is the sum-to-zero normal and its
    draws carry minus the sum of the free effects, which the engine applies to the last pair as
    any effect."""
    from sintercal.engine.scene import model_values
    from sintercal.problem import space_from_case

    case = load_case(POOLED)
    pop = case.population
    last = case.experiments[-1].name
    assert pop.derived == pop.effects[last] and pop.centred
    box = {p.name: (p.lower, p.upper) for p in case.parameters}
    assert box[pop.derived] == (-3 * pop.bound, 3 * pop.bound)
    assert box[pop.effects[case.experiments[0].name]] == (-pop.bound, pop.bound)
    space = space_from_case(case)
    assert space.population.derived == pop.derived and space.sampled_dim == space.dim - 1
    theta = space.from_unit(np.full((1, space.dim), 0.6))
    free = [pop.effects[e.name] for e in case.experiments[:-1]]
    values = dict(zip(space.names, theta[0]))
    assert values[pop.derived] == pytest.approx(-sum(values[f] for f in free), rel=1e-12)
    shifted = model_values(case, values, last)
    assert shifted["fluidity"] == pytest.approx(values["fluidity"] * np.exp(values[pop.derived]), rel=1e-12)


def test_an_effect_scales_the_shared_parameter_of_its_own_pair_only():
    """u_i = log 2 on one pair is that pair run with twice the shared fluidity; u = 0 is the
    shared model (the limit tau -> 0 of the population) to the last bit."""
    from sintercal import problem

    loaded = load_case(POOLED)
    case = replace(loaded, scene=replace(loaded.scene, end_time_s=2.0))  # the first measured points tell
    shared = replace(case, parameters=tuple(p for p in case.parameters if not p.role), population=None)
    names = [p.name for p in case.parameters]
    theta = np.zeros((2, len(names)))
    theta[:, names.index("fluidity")] = [1.5, 1.5]
    theta[:, names.index("separation_distance")] = [2e-7, 2e-7]
    theta[:, names.index("sinter_adhesion_ratio")] = [0.05, 0.05]
    theta[:, names.index("fluidity_spread")] = 0.4
    theta[1, names.index(case.population.effects[case.experiments[0].name])] = np.log(2.0)  # row 1: first pair
    pooled = problem.BatchModel(case).runs(theta)
    base = problem.BatchModel(shared).runs(np.array([[1.5, 2e-7, 0.05], [3.0, 2e-7, 0.05]]))
    first, second = (e.name for e in case.experiments[:2])
    assert np.array_equal(pooled[second]["neck_ratio"][0], base[second]["neck_ratio"][0])
    assert np.array_equal(pooled[first]["neck_ratio"][0], base[first]["neck_ratio"][0])
    assert np.array_equal(pooled[second]["neck_ratio"][1], base[second]["neck_ratio"][0])
    assert np.allclose(pooled[first]["neck_ratio"][1], base[first]["neck_ratio"][1], rtol=1e-12, atol=0)
    assert not np.allclose(pooled[first]["neck_ratio"][1], pooled[first]["neck_ratio"][0])


def test_each_pair_takes_its_own_radius():
    from sintercal.engine import build_scene

    case = load_case(POOLED)
    radii = [build_scene(case, experiment=e.name).radius for e in case.experiments]
    assert radii == [e.scene.radius_m for e in case.experiments]
    assert len(set(radii)) == len(radii)


@pytest.mark.parametrize("edit, key, match", [
    (lambda t: t.replace("parameter: fluidity", "parameter: viscosity"), "population.parameter",
     "not a calibrated parameter"),
    (lambda t: t.replace("spread: {upper: 1.5}", "spread: {upper: 1.5}\n  effect_bound: 2.0"),
     "population.effect_bound", "twice spread.upper"),
    (lambda t: t.replace("  scale: log                        # each", "  scale: exp   # each"),
     "population.scale", "exp"),
    # centred about a radius trend, the last two pairs of one radius: their effects cannot both be derived
    (lambda t: t.replace("  centred: true ", "  covariate: {name: radius_m, slope_bound: 5.0}\n  centred: true ")
     .replace("radius_m: 32.10e-6", "radius_m: 30.44e-6"), "population.covariate", "same covariate"),
])
def test_bad_population_blocks_are_refused_naming_the_key(tmp_path, edit, key, match):
    path = _edited_pooled(tmp_path, edit)
    with pytest.raises(ConfigError) as err:
        load_case(path)
    assert key in str(err.value) and match in str(err.value)


def test_data_check_accepts_real_pairs_past_coalescence_and_refuses_a_diameter_ratio(tmp_path):
    """The 28.9 um replicate reaches a/R 1.305 (beyond 2^(1/3) = 1.26, as digitised pairs do); a
    series in a/D x 2 or in percent is still refused, naming the file, the column and the value."""
    from sintercal.config.experiments import check_plausible, read_series

    path = REPO / "data" / "experimental" / "pa12_isothermal_r28.9um_neck.csv"
    times, values = read_series(path, "neck_ratio")
    assert values.max() == pytest.approx(1.305)
    check_plausible(path, "neck_ratio", times, values, 180.0)
    bad = tmp_path / "percent.csv"
    bad.write_text("time_s,neck_ratio\n0.0,0.0\n1.0,49.2\n")
    t, v = read_series(bad, "neck_ratio")
    with pytest.raises(ConfigError) as err:
        check_plausible(bad, "neck_ratio", t, v, 180.0)
    assert str(bad) in str(err.value) and "neck_ratio" in str(err.value) and "49.2" in str(err.value)


def test_a_held_out_pair_is_a_new_draw_from_the_population():
    """The hold-out of a pooled case gets an effect column of its own, drawn per posterior draw
    with that draw's tau (the best sample: u = 0); the calibrated pairs' effects do not reach it.
    The shipped case is centred on its three calibrated pairs' mean: N(0, tau^2 (1 + 1/3))."""
    from sintercal.predictive import holdout_case, posterior_runs

    case = load_case(REPO / "config" / "cases" / "pa12_isothermal_pooled_without_r30p4.yaml")
    assert case.holdout_experiment.name == "pa12_r30p4"
    assert "pa12_r30p4" not in case.population.effects
    predict = holdout_case(case)
    assert predict.population.effects["pa12_r30p4"] == "fluidity_effect_pa12_r30p4"
    assert predict.parameters[-1].experiments == ("pa12_r30p4",)

    k = len(case.parameters)
    spread = [p.name for p in case.parameters].index("fluidity_spread")
    n = 4000
    theta = np.zeros((n, k))
    theta[:, 0] = 1.5
    theta[:, spread] = np.where(np.arange(n) < n // 2, 0.2, 0.6)  # two spreads, half of the draws each
    rows, weights = posterior_runs(_Recorder(predict), theta, np.ones(n), np.arange(n, dtype=float),
                                   2000, seed=4, new_pair="pa12_r30p4")
    assert rows.shape == (2001, k + 1) and weights[0] == 0 and np.all(weights[1:] == 1)
    assert rows[0, -1] == 0.0 and rows[0, spread] == 0.6  # the best sample (the last): the typical pair
    u, tau = rows[1:, -1], rows[1:, spread]
    assert case.population.centred and len(case.population.effects) == 3
    for spread in (0.2, 0.6):
        sd = np.std(u[tau == spread])
        assert sd == pytest.approx(spread * np.sqrt(1.0 + 1.0 / 3.0), rel=0.05)


@pytest.mark.slow
def test_sbc_smoke_run_of_the_pooled_filter():
    """Twenty replicates of benchmarks/pooled_coverage.py (truths, spread, effects, sigma and the
    noise's correlation time drawn from the prior the analysis assumes): every run reaches the
    posterior, and the 50 % and 90 % coverage of the shared parameters, the spread and the effects
    lie inside the binomial 99 % band (the 200-replicate runs, free and centred effects:
    docs/verification.md; centred effects are checked against an exact posterior above). A sixth
    pair of each replicate's population, predicted as the pipeline predicts a hold-out, keeps its
    points inside the band of a new measurement near the nominal rate, and where its miss falls
    among those its band allows (``rmse_quantile``) passes a uniformity test."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    import pooled_coverage

    rows = pooled_coverage.run(20, processes=2, settings="light")  # replicates seeded each
    assert rows.groupby("replicate")["converged"].first().all()
    summary = pooled_coverage.summarise(rows)
    assert set(summary["quantity"]) == {"c", "x0", "tau", "u (effects)"}
    assert summary["inside_band"].all(), summary
    # each replicate's proposals at beta = 1: a Kish ESS / N of their own samples, in (0, 1]
    per = rows.groupby("replicate")["iteration_ess_per_n"].first()
    assert ((per > 0) & (per <= 1)).all(), per
    # a sixth pair of each replicate's population, predicted like a hold-out: its points inside
    # the band of a new measurement near the nominal 90 %, and its miss where the band allows
    new = pooled_coverage.new_pair_summary(rows).iloc[0]
    assert 0.8 <= new["inside_90_mean"] <= 0.98, new
    assert new["rmse_quantile_ks_pvalue"] > 0.01, new


def test_a_pair_never_measured_carries_the_spread_between_pairs():
    """predict: a 40 um pair of the pooled replicates. With every posterior draw equal, its model
    band has zero width at tau = 0 and widens with the spread; the band of a new measurement is
    wider than the model's; its radius is its own."""
    from sintercal.predictive import prediction_table

    case = load_case(POOLED)
    case = replace(case, scene=replace(case.scene, end_time_s=1.5))
    for e in case.experiments:  # the calibrated series the sigma is learned on, cut to the scene
        times, values = e.data["neck_ratio"]
        case = case.with_experiment(e.with_series("neck_ratio", times[times <= 1.5], values[times <= 1.5]))
    assert [p.name for p in case.predict] == ["pa12_r40p0"]
    k = len(case.parameters)
    widths = []
    for tau in (0.0, 0.3):
        theta = np.tile(np.r_[1.7, 2.0e-7, 0.0016, tau, np.zeros(k - 4)], (6, 1))  # C1, delta_c, f_s/k1, tau
        table = prediction_table(case, theta, np.ones(6), np.zeros(6), n_draws=40, seed=1)
        neck = table[table["observable"] == "neck_ratio"]
        assert (neck["radius_m"] == 40.0e-6).all() and neck["n_draws"].iloc[0] == 40
        late = neck[neck["time_s"] > 1.0]
        widths.append(float((late["q95"] - late["q05"]).mean()))
        measured = float((late["q95_measured"] - late["q05_measured"]).mean())
        assert measured > widths[-1]  # the noise widens the band (Monte Carlo: on average)
    assert widths[0] < 1e-12 < 0.02 < widths[1]


def test_a_predicted_pair_needs_a_name_of_its_own(tmp_path):
    path = _edited_pooled(tmp_path, lambda t: t.replace("  - name: pa12_r40p0", "  - name: pa12_r30p4"))
    with pytest.raises(ConfigError) as err:
        load_case(path)
    assert "predict.0.name" in str(err.value) and "pa12_r30p4" in str(err.value)


def test_a_trend_with_the_energy_shifts_each_pair_by_slope_times_its_relative_energy():
    """population.covariate: experiment i's shift is u_i + slope (E_i - E_ref)/E_ref; the held-out
    and predicted pairs get their own relative energies, and u = slope = 0 is the shared model."""
    from sintercal.engine import model_values

    case = load_case(REPO / "config" / "cases" / "ps_joint_kinetic_pooled_without_e23.yaml")
    pop = case.population
    assert pop.slope_name == "viscosity_slope" and case.parameters[-1].name == "viscosity_slope"
    x = pop.covariate_values
    reference = np.mean([19.0, 21.0, 25.0, 27.0])  # uJ: the calibrated energies
    assert x["ps_e19"] == pytest.approx(19.0 / reference - 1.0, rel=1e-12)
    assert x["ps_e23"] == pytest.approx(23.0 / reference - 1.0, abs=1e-12)  # held out: 0
    full = load_case(REPO / "config" / "cases" / "ps_joint_kinetic_pooled.yaml")
    from sintercal.config.case import covariate_value
    from sintercal.predictive import holdout_case

    e26 = next(p for p in full.predict if p.name == "ps_e26")
    assert "ps_e26" not in full.population.covariate_values  # predicted pairs: no part of the key
    assert covariate_value(full, e26) == pytest.approx(26.0 / 23.0 - 1.0, rel=1e-12)
    predicted = holdout_case(replace(full, holdout_experiment=e26))
    assert predicted.population.covariate_values["ps_e26"] == pytest.approx(26.0 / 23.0 - 1.0, rel=1e-12)
    values = {p.name: 0.0 for p in case.parameters if p.role}
    values["viscosity"] = 1.0e13
    assert model_values(case, values, "ps_e19")["viscosity"] == 1.0e13
    values.update(viscosity_slope=-9.0, viscosity_effect_ps_e19=0.5)
    shifted = model_values(case, values, "ps_e19")["viscosity"]
    assert shifted == pytest.approx(1.0e13 * np.exp(0.5 - 9.0 * x["ps_e19"]), rel=1e-12)
    assert model_values(case, values, "ps_e21")["viscosity"] == pytest.approx(1.0e13 * np.exp(-9.0 * x["ps_e21"]), rel=1e-12)


def test_a_pair_outside_the_calibrated_energies_is_flagged_as_an_extrapolation_of_the_trend():
    """Left out, 19 and 27 uJ lie outside the energies that calibrate the trend (21-27, 19-25 uJ):
    their predictions extrapolate it; 21, 23 and 25 uJ, and the pairs to predict at 20-26 uJ, lie
    inside; a pooled case without a trend (the PA12 replicates) extrapolates nothing."""
    from sintercal.config.case import covariate_extrapolated

    cases = REPO / "config" / "cases"
    for energy in (19, 21, 23, 25, 27):
        case = load_case(cases / f"ps_joint_kinetic_pooled_without_e{energy}.yaml")
        assert covariate_extrapolated(case, case.holdout_experiment) == (energy in (19, 27)), energy
    full = load_case(cases / "ps_joint_kinetic_pooled.yaml")
    assert [covariate_extrapolated(full, e) for e in full.predict] == [False] * 4
    beyond = replace(full.predict[0], name="ps_e30", scene=replace(full.predict[0].scene, laser_energy_J=30.0e-6))
    assert covariate_extrapolated(full, beyond)
    pa12 = load_case(cases / "pa12_isothermal_pooled_without_r25p8.yaml")
    assert not covariate_extrapolated(pa12, pa12.holdout_experiment)


def test_a_pair_to_predict_needs_shared_parameters_only(tmp_path):
    """ps_joint has one fluidity per energy: a pair never measured would run at an uncalibrated
    value, so predicting one there is refused, naming the per-experiment parameter."""
    cases = tmp_path / "config" / "cases"
    cases.mkdir(parents=True)
    (tmp_path / "config" / "materials").symlink_to(REPO / "config" / "materials")
    (tmp_path / "data").symlink_to(REPO / "data")
    text = (REPO / "config" / "cases" / "ps_joint.yaml").read_text()
    (cases / "ps_joint.yaml").write_text(text + "\npredict:\n  - {name: ps_e22, scene: {laser_energy_J: 22.0e-6}}\n")
    with pytest.raises(ConfigError) as err:
        load_case(cases / "ps_joint.yaml")
    assert "shared parameters only" in str(err.value) and "parameters." in str(err.value)


def test_the_time_step_bound_covers_a_pooled_stiffness_with_a_trend():
    """The stiffest value any pair can reach (the shared box's top shifted by the largest effect and
    by the trend's slope times the pair's covariate) sets the time step: no pair's stiffness at any
    corner of the box exceeds the bound, and the bound is reached."""
    from sintercal.engine import model_values
    from sintercal.engine.scene import _max_over_box

    def par(name, model, lower, upper, role=None, experiments=None):
        return Parameter(name=name, model=model, unit="N/m" if model else "-", lower=lower, upper=upper,
                         scale="log" if model else "linear", role=role, experiments=experiments)

    case = replace(load_case(POOLED), name="t", parameters=(
        par("stiffness", "stiffness", 1e-5, 1e-3),
        par("stiffness_spread", None, 0.0, 0.5, "spread"),
        par("stiffness_effect_a", None, -2.0, 2.0, "effect", ("a",)),
        par("stiffness_effect_b", None, -2.0, 2.0, "effect", ("b",)),
        par("stiffness_slope", None, -5.0, 5.0, "slope")),
        population=Population(parameter="stiffness", scale="log", spread=Spread(upper=0.5), model="stiffness",
                              bound=2.0, effects={"a": "stiffness_effect_a", "b": "stiffness_effect_b"},
                              slope_name="stiffness_slope", covariate_values={"a": -0.1, "b": 0.2}))
    bound = _max_over_box(case, "stiffness", 1e-4)
    assert bound == pytest.approx(1e-3 * np.exp(2.0 + 5.0 * 0.2), rel=1e-12)
    reached = max(model_values(case, {"stiffness": 1e-3, f"stiffness_effect_{e}": u, "stiffness_slope": m},
                               e)["stiffness"]
                  for e in ("a", "b") for u in (-2.0, 2.0) for m in (-5.0, 5.0))
    assert reached == pytest.approx(bound, rel=1e-12)
    no_trend = replace(case, population=replace(case.population, slope_name=None))
    assert _max_over_box(no_trend, "stiffness", 1e-4) == pytest.approx(1e-3 * np.exp(2.0), rel=1e-12)
