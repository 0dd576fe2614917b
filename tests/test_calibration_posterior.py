"""The bayesian likelihood: noise models, tempering to beta = 1, evidence, known posteriors."""

import dataclasses
import logging
import warnings

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.special import gammaln, logsumexp

from sintercal.calibration import Experiment, IterativeFilter, ParameterSpace
from sintercal.calibration.noise import NoiseModel, effective_points, innovation_sum_of_squares
from sintercal.calibration.tempering import log_evidence, solve_beta
from sintercal.errors import ConfigError, InputError


def test_student_t_marginal_equals_integral_over_sigma2():
    """The analytic marginal over sigma^2 ~ InvGamma(a, b) equals quadrature to 1e-8."""
    rng = np.random.default_rng(1)
    r = rng.normal(0, 0.02, size=(1, 7))
    noise = NoiseModel("estimated", scale=0.01, shape=2.0)
    a, b = 2.0, 2.0 * 0.01 ** 2
    s = float(np.sum(r ** 2))

    def integrand(u):  # N(r; 0, v I) * InvGamma(v; a, b) dv with v = exp(u)
        v = np.exp(u)
        return np.exp(-0.5 * s / v - 3.5 * np.log(2 * np.pi * v)
                      + stats.invgamma.logpdf(v, a, scale=b) + u)

    total, err = integrate.quad(integrand, np.log(1e-9), np.log(1.0), points=[np.log(4e-4)],
                                limit=400, epsabs=0, epsrel=1e-13)
    assert abs(noise.log_likelihood(r, np.arange(7.0))[0] - np.log(total)) < 1e-8


def test_fixed_sigma_is_the_gaussian_density():
    r = np.array([[0.3, -1.2, 0.5, 2.0]])
    noise = NoiseModel("fixed", sigma=1.5)
    want = np.sum(stats.norm.logpdf(r, scale=1.5))
    assert noise.log_likelihood(r, np.arange(4.0))[0] == pytest.approx(want, abs=1e-12)


def test_ar1_equals_multivariate_normal_with_ou_covariance():
    """The innovation form equals the full Ornstein-Uhlenbeck Gaussian on an uneven grid."""
    t = np.array([0.0, 0.1, 0.15, 0.4, 0.41, 1.0])
    tau, sigma = 0.2, 0.7
    cov = sigma ** 2 * np.exp(-np.abs(t[:, None] - t[None, :]) / tau)
    r = np.random.default_rng(3).multivariate_normal(np.zeros(t.size), cov, size=3)
    noise = NoiseModel("fixed", sigma=sigma, correlation="ar1", correlation_time_s=tau)
    want = stats.multivariate_normal(np.zeros(t.size), cov).logpdf(r)
    np.testing.assert_allclose(noise.log_likelihood(r, t), want, rtol=0, atol=1e-10)


def test_matern32_equals_multivariate_normal_with_its_covariance_and_breaks():
    """The whitened form equals the full Gaussian of the Matern-3/2 covariance on an uneven grid,
    block-diagonal across a break (the two segments independent)."""
    t = np.array([0.0, 0.1, 0.15, 0.4, 0.41, 1.0, 1.3, 1.32])
    length, sigma = 0.3, 0.7
    d = np.sqrt(3.0) * np.abs(t[:, None] - t[None, :]) / length
    cov = sigma ** 2 * (1.0 + d) * np.exp(-d)
    cov[(t[:, None] <= 0.5) != (t[None, :] <= 0.5)] = 0.0
    r = np.random.default_rng(3).multivariate_normal(np.zeros(t.size), cov, size=3)
    noise = NoiseModel("fixed", sigma=sigma, correlation="matern32", correlation_time_s=length,
                       correlation_breaks_s=(0.5,))
    want = stats.multivariate_normal(np.zeros(t.size), cov).logpdf(r)
    np.testing.assert_allclose(noise.log_likelihood(r, t), want, rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match="singular"):  # a repeated time: no density
        NoiseModel("fixed", sigma=sigma, correlation="matern32", correlation_time_s=length).log_likelihood(
            r[:, :3], np.array([0.0, 0.1, 0.1]))


def test_matern32_carries_a_smooth_misfits_size_where_ar1_does_not():
    """Residuals drawn from a smooth (Matern-3/2, length 0.5 s) process of sigma 3 on a 0.018 s
    grid: sigma's posterior under that correlation centres on 3, while an AR(1) at 0.1 s reads the
    smooth path as one of a third of the size (its innovations see only the small steps), so the
    band of a new measurement it implies would be three times too narrow."""
    from sintercal.calibration.noise import matern32_factor

    t = np.linspace(0.0, 2.5, 141)
    r = 3.0 * (np.random.default_rng(1).standard_normal((200, t.size)) @ matern32_factor(t, 0.5).T)

    def sigma_median(noise):
        s, log_det = noise.sum_of_squares(r, t)
        return float(np.median(noise.draw_sigma_given(s, t.size, np.random.default_rng(0), log_det)))

    smooth = sigma_median(NoiseModel("estimated", scale=1.5, correlation="matern32", correlation_time_s=0.5))
    rough = sigma_median(NoiseModel("estimated", scale=1.5, correlation="ar1", correlation_time_s=0.1))
    assert smooth == pytest.approx(3.0, rel=0.05)
    assert rough < 0.35 * 3.0


def test_ar1_effective_points_limits():
    t = np.linspace(0, 1, 101)
    assert effective_points(t) == 101
    assert effective_points(t, "ar1", 1e-6) == pytest.approx(101, rel=1e-9)  # independent
    assert effective_points(t, "ar1", 10.0) < 2  # one long correlated excursion
    s, log_det = innovation_sum_of_squares(np.ones((1, t.size)), t, "ar1", 1e6)
    assert s[0] == pytest.approx(1.0, rel=1e-4)  # a constant offset is one innovation
    assert log_det > 0


def test_noise_settings_refused_with_key():
    with pytest.raises(ConfigError) as e:
        NoiseModel("fixed", sigma=-1.0)
    assert e.value.key == "noise.sigma"
    with pytest.raises(ConfigError):
        NoiseModel("estimated", scale=0.01, correlation="ar1")  # no tau
    with pytest.raises(ConfigError) as e:
        NoiseModel.from_dict({"kind": "estimated", "scale": 0.01, "sigmaa": 1})
    assert e.value.key == "noise.sigmaa"


def test_solve_beta_hits_the_target_and_never_decreases():
    rng = np.random.default_rng(0)
    ll = -0.5 * rng.chisquare(20, size=400) * 30
    base = np.zeros(400)
    sol = solve_beta(ll, base, 0.0, 0.3, n_ref=400)
    assert 0 < sol.beta < 1 and sol.ess == pytest.approx(0.3, rel=1e-8)
    assert solve_beta(ll, base, 0.9, 0.3, n_ref=400).beta == 0.9  # stays, never goes back
    assert solve_beta(ll * 1e-6, base, 0.0, 0.3, n_ref=400).beta == 1.0  # flat: posterior at once


def test_evidence_of_uniform_samples_is_the_mean_likelihood():
    with np.errstate(divide="ignore"):  # a zero likelihood: -inf
        ll = np.log(np.array([1.0, 3.0, 0.0, 2.0]))
    ev = log_evidence(ll, np.zeros(4))
    assert ev.log_evidence == pytest.approx(np.log(1.5), abs=1e-14)
    w = np.array([1, 3, 0, 2]) / 6
    assert ev.mc_error == pytest.approx(np.sqrt(np.sum(w ** 2) - 1 / 4), abs=1e-14)


def _linear_problem(n_obs=12, sigma=0.05, seed=4):
    """y = a + b x + N(0, sigma^2): conjugate with a flat prior on a wide box."""
    x = np.linspace(0.0, 1.0, n_obs)
    rng = np.random.default_rng(seed)
    y = 0.4 + 1.3 * x + rng.normal(0, sigma, n_obs)
    A = np.stack([np.ones_like(x), x], axis=1)
    cov = sigma ** 2 * np.linalg.inv(A.T @ A)
    mean = np.linalg.solve(A.T @ A, A.T @ y)
    lower, upper = np.array([-1.0, -1.0]), np.array([2.0, 4.0])
    space = ParameterSpace([{"name": "a", "lower": -1.0, "upper": 2.0},
                            {"name": "b", "lower": -1.0, "upper": 4.0}])
    # evidence: flat prior 1/V times the Gaussian integral (the box holds > 30 sigma each way)
    resid = y - A @ mean
    log_z = (-np.log(np.prod(upper - lower)) - 0.5 * n_obs * np.log(2 * np.pi * sigma ** 2)
             - 0.5 * resid @ resid / sigma ** 2 + 0.5 * np.linalg.slogdet(2 * np.pi * cov)[1])
    obs = Experiment("lin", x, ("y",), y, noise={"kind": "fixed", "sigma": sigma})

    def model(theta):
        return {"lin": (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :])}

    return space, obs, model, mean, cov, log_z


def test_known_sigma_linear_gaussian_posterior_and_evidence():
    """The filter's beta = 1 posterior and evidence equal the conjugate analytic ones within 3
    Monte-Carlo standard errors."""
    space, obs, model, mean, cov, log_z = _linear_problem()
    f = IterativeFilter(space, obs, {"n_samples": 200, "max_num_components": 1,
                                     "posterior_ess": 400}, seed=0)
    recs = f.run(model, 20)
    last = [r for r in recs if r.analysed][-1]
    assert last.converged and last.beta == 1.0 and last.ess_pooled >= 400
    betas = [r.beta for r in recs if r.analysed]
    assert np.all(np.diff(betas) >= 0) and betas[-1] == 1.0 and betas[0] < 1.0
    post = last.posterior
    sd = np.sqrt(np.diag(cov))
    assert np.all(post.mean_se < 0.1 * sd)  # precise enough to mean something
    assert np.all(np.abs(post.mean - mean) < 3 * post.mean_se), (post.mean, mean, post.mean_se)
    for q, se, z in ((post.q05, post.q05_se, -1.6448536), (post.q50, post.q50_se, 0.0),
                     (post.q95, post.q95_se, 1.6448536)):
        assert np.all(np.abs(q - (mean + z * sd)) < 3 * se), (q, mean + z * sd, se)
    assert abs(last.log_evidence - log_z) < max(3 * last.log_evidence_se, 1e-3), (
        last.log_evidence, log_z, last.log_evidence_se)


def test_estimated_sigma_posterior_matches_quadrature():
    """With sigma marginalised, the posterior mean of a equals a direct quadrature of the
    Student-t likelihood over (a, b)."""
    space, obs, model, _, _, _ = _linear_problem(sigma=0.08, seed=9)
    obs.noise = NoiseModel("estimated", scale=0.05, shape=1.0)
    f = IterativeFilter(space, obs, {"n_samples": 200, "max_num_components": 1,
                                     "posterior_ess": 400}, seed=1)
    last = [r for r in f.run(model, 20) if r.analysed][-1]
    assert last.converged
    a = np.linspace(-0.2, 1.0, 241)
    b = np.linspace(0.2, 2.4, 241)
    A, B = np.meshgrid(a, b, indexing="ij")
    theta = np.stack([A.ravel(), B.ravel()], axis=1)
    ll = obs.noise.log_likelihood(model(theta)["lin"][1][:, 0] - obs.values[0], obs.times)
    w = np.exp(ll - logsumexp(ll))
    exact = w @ theta
    assert np.all(np.abs(last.posterior.mean - exact) < 3 * last.posterior.mean_se)


def test_stopping_short_of_beta_one_is_reported(caplog):
    space, obs, model, *_ = _linear_problem(sigma=0.002)  # sharp: many tempering stages
    f = IterativeFilter(space, obs, {"n_samples": 20, "max_num_components": 1}, seed=0)
    with caplog.at_level(logging.WARNING, logger="sintercal.calibration"):
        recs = f.run(model, 2)
    done = [r for r in recs if r.analysed]
    assert len(done) == 2 and done[-1].beta < 1.0 and not done[-1].converged
    assert any("short of the posterior" in r.getMessage() for r in caplog.records)


def test_bayesian_likelihood_needs_a_noise_model():
    space, obs, model, *_ = _linear_problem()
    obs.noise = None
    with pytest.raises(InputError, match="no noise model"):
        IterativeFilter(space, obs, {"n_samples": 20}, seed=0).run(model, 1)


def test_resumed_tempered_run_is_bit_identical(tmp_path):
    space, obs, model, *_ = _linear_problem()
    settings = {"n_samples": 50, "max_num_components": 1}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = IterativeFilter(space, obs, settings, seed=3).run(model, 8, store=tmp_path / "a")
        IterativeFilter(space, obs, settings, seed=3).run(model, 2, store=tmp_path / "b")
        resumed = IterativeFilter(space, obs, settings, seed=3).run(model, 8, store=tmp_path / "b")
    assert len(whole) == len(resumed)
    for x, y in zip(whole, resumed):
        np.testing.assert_array_equal(x.samples, y.samples)
        if x.analysed:
            np.testing.assert_array_equal(x.weights, y.weights)
            assert x.beta == y.beta and x.log_evidence == y.log_evidence


def test_memoised_proposal_densities_give_the_weights_of_a_fresh_analysis():
    """The filter's loop keeps the proposals' densities at the pooled samples from one
    iteration to the next; every iteration's pooled weights, evidence and posterior equal, bit for
    bit, those of an analysis that evaluates the whole table afresh."""
    from sintercal.calibration.filter import analyse
    from sintercal.calibration.posterior import ProposalDensities, log_mixture_density

    space, obs, model, *_ = _linear_problem(sigma=0.01)
    f = IterativeFilter(space, obs, {"n_samples": 60, "max_num_components": 2}, seed=5)
    recs = [r for r in f.run(model, 9) if r.analysed]
    assert len(recs) == 9 and any(r.proposal is not None and r.proposal.n_components > 2
                                  for r in recs)
    for k, rec in enumerate(recs):
        fresh = analyse(space, f.observations, f.settings, rec, history=recs[:k])
        np.testing.assert_array_equal(fresh.weights, rec.weights)
        assert fresh.beta == rec.beta and fresh.log_evidence == rec.log_evidence
        np.testing.assert_array_equal(fresh.posterior.q50_se, rec.posterior.q50_se)
    # a block is reused only for the same objects: another proposal at the same index is evaluated
    memo = ProposalDensities()
    samples = [r.samples for r in recs[:3]]
    first = log_mixture_density(space, samples, [r.proposal for r in recs[:3]], memo)
    swapped = [recs[0].proposal, recs[1].proposal, recs[5].proposal]
    np.testing.assert_array_equal(log_mixture_density(space, samples, swapped, memo),
                                  log_mixture_density(space, samples, swapped))
    assert not np.array_equal(first, log_mixture_density(space, samples, swapped, memo))


def test_mixture_density_with_shared_coordinates_is_each_proposal_on_its_own_bit_for_bit():
    """A block of samples' coordinates are computed once for all the proposals evaluated at it,
    and a mixture's normalising constants once: the pooled density equals, bit for bit, the one
    built from each proposal evaluated on its own (a long run's weights and tables do not move),
    with the memo and without, samples outside the box included."""
    from sintercal.calibration.posterior import ProposalDensities, log_mixture_density
    from sintercal.calibration.proposal import Mixture, log_proposal_density
    from sintercal.calibration.weights import logsumexp as plain_logsumexp

    rng = np.random.default_rng(11)
    space = ParameterSpace([{"name": f"x{i}", "lower": 0.0, "upper": 1.0} for i in range(3)])
    proposals = [None]
    for _ in range(7):
        a = rng.normal(size=(2, 3, 3))
        proposals.append(Mixture(rng.dirichlet([1.0, 1.0]), rng.normal(size=(2, 3)),
                                 a @ a.transpose(0, 2, 1) + 0.1 * np.eye(3)))
    samples = [rng.uniform(size=(int(rng.integers(300, 700)), 3)) for _ in proposals]
    samples[3][:5] = 1.5  # outside: -inf under every mixture, 0 under the uniform design
    theta = np.concatenate(samples)
    n_k = np.array([len(s) for s in samples], dtype=float)
    whole = plain_logsumexp(np.stack([log_proposal_density(space, q, theta) for q in proposals])
                            + np.log(n_k / n_k.sum())[:, None], axis=0)
    for memo in (None, ProposalDensities()):
        got = log_mixture_density(space, samples, proposals, memo)
        assert got.tobytes() == whole.tobytes()
    assert np.isfinite(whole).all()  # the uniform design keeps the outside samples finite
    # a mixture's density with its normalising constants computed once: the textbook formula
    q, z = proposals[4], rng.normal(size=(50, 3))
    direct = [np.log(q.weights[k]) + stats.multivariate_normal(q.means[k], q.covariances[k]).logpdf(z)
              for k in range(q.n_components)]
    np.testing.assert_allclose(q.log_pdf(z), logsumexp(direct, axis=0), rtol=1e-12)
    with warnings.catch_warnings():  # an emptied component weighs nothing and warns of nothing
        warnings.simplefilter("error")
        emptied = Mixture(np.array([1.0, 0.0]), q.means, q.covariances)
        np.testing.assert_allclose(emptied.log_pdf(z),
                                   stats.multivariate_normal(q.means[0], q.covariances[0]).logpdf(z), rtol=1e-12)


def test_batched_mixture_densities_are_each_mixture_on_its_own_bit_for_bit(monkeypatch):
    """The memo evaluates many proposals at a block in batched solves, in batches bounded in
    memory: each row equals, bit for bit, the mixture's own density, whatever the batch bound, for
    mixtures of one to four components (an emptied one included) and beside the uniform design."""
    from sintercal.calibration import proposal
    from sintercal.calibration.proposal import Mixture, log_mixture_pdfs, log_proposal_density

    rng = np.random.default_rng(4)
    mixtures = []
    for size in (1, 2, 4, 2, 3, 4, 1, 3):
        a = rng.normal(size=(size, 4, 4))
        weights = rng.dirichlet(np.ones(size))
        if size == 3:
            weights = np.array([0.6, 0.4, 0.0])
        mixtures.append(Mixture(weights, rng.normal(size=(size, 4)), a @ a.transpose(0, 2, 1) + 0.1 * np.eye(4)))
    z = rng.normal(size=(301, 4))
    alone = [m.log_pdf(z).tobytes() for m in mixtures]
    for bound in (1, 3000, 10**8):
        monkeypatch.setattr(proposal, "_BATCH_VALUES", bound)
        assert [row.tobytes() for row in log_mixture_pdfs(mixtures, z)] == alone
    space = ParameterSpace([{"name": f"x{i}", "lower": 0.0, "upper": 1.0} for i in range(4)])
    theta = rng.uniform(size=(50, 4))
    theta[:3] = 1.5  # outside the box
    proposals = [None, *mixtures]
    together = proposal.log_proposal_densities(space, proposals, theta)
    assert [row.tobytes() for row in together] == [log_proposal_density(space, q, theta).tobytes() for q in proposals]
    assert np.all(together[1:, :3] == -np.inf) and np.all(together[0] == 0.0)


def test_stored_density_increments_give_a_job_the_weights_of_a_fresh_analysis(tmp_path, monkeypatch):
    """The cluster path analyses each iteration in a process of its own, reading the earlier ones
    from their files: with the share of the proposals' densities each of them stored, a job
    evaluates the new iteration's block and the new proposal only, (2k + 1) N rows at iteration
    k instead of (k + 1)^2 N, and its weights, beta and evidence equal the in-process run's, bit
    for bit; a history without stored densities is evaluated afresh, to the same bits."""
    from sintercal.calibration import posterior
    from sintercal.calibration.filter import analyse
    from sintercal.calibration.posterior import ProposalDensities
    from sintercal.calibration.store import read_records, write_record

    space, obs, model, *_ = _linear_problem(sigma=0.01)
    f = IterativeFilter(space, obs, {"n_samples": 60, "max_num_components": 2}, seed=5)
    recs = [r for r in f.run(model, 9) if r.analysed]
    evaluated = []
    real = posterior.log_proposal_densities
    monkeypatch.setattr(posterior, "log_proposal_densities",
                        lambda sp, qs, theta, *free: evaluated.append(len(qs) * len(theta)) or real(sp, qs, theta, *free))
    files = []
    for k, rec in enumerate(recs):
        history = read_records(files) if files else []
        memo = ProposalDensities.from_history(space, history)
        evaluated.clear()
        done = analyse(space, f.observations, f.settings, rec, history=history, densities=memo)
        assert sum(evaluated) == (2 * k + 1) * 60
        np.testing.assert_array_equal(done.weights, rec.weights)
        assert done.beta == rec.beta and done.log_evidence == rec.log_evidence
        done.densities = memo.increment(k, done.n_samples)
        files.append(tmp_path / f"analysed_{k:03d}.h5")
        write_record(files[-1], done, space)
    bare = [dataclasses.replace(r, densities=None) for r in read_records(files[:-1])]
    evaluated.clear()
    fresh = analyse(space, f.observations, f.settings, recs[-1], history=bare,
                    densities=ProposalDensities.from_history(space, bare))
    assert sum(evaluated) == 9 * 9 * 60
    np.testing.assert_array_equal(fresh.weights, recs[-1].weights)


def test_bound_pile_up_is_flagged_and_logged_once(caplog):
    """A box whose upper bound cuts the posterior: at_bound in the summary, one log line per run."""
    x = np.linspace(0.0, 1.0, 12)
    y = 0.4 + 1.3 * x
    space = ParameterSpace([{"name": "a", "lower": -1.0, "upper": 2.0},
                            {"name": "b", "lower": -1.0, "upper": 1.0}])  # truth b = 1.3 outside
    obs = Experiment("lin", x, ("y",), y, noise={"kind": "fixed", "sigma": 0.05})

    def model(theta):
        return {"lin": (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :])}

    with caplog.at_level(logging.WARNING, logger="sintercal.calibration"):
        recs = IterativeFilter(space, obs, {"n_samples": 60, "max_num_components": 1},
                               seed=0).run(model, 12)
    last = [r for r in recs if r.analysed][-1]
    assert last.posterior.at_bound == ("b",)
    pile = [r for r in caplog.records if "piles up against a bound" in r.getMessage()]
    assert len(pile) == 1 and "'b'" in pile[0].getMessage()


def _series(name, times, values, noise):
    return Experiment(name, times, ("neck_ratio",), values, noise=noise)


def test_a_noise_group_is_one_series_of_all_its_points():
    """Two independent series sharing one sigma: the likelihood is that of one series holding all
    their points (exact), and differs from two series with a sigma each."""
    from sintercal.calibration import Observations
    from sintercal.calibration.likelihood import compute_log_likelihood

    rng = np.random.default_rng(5)
    t1, t2 = np.linspace(0, 1, 7), np.linspace(0, 2, 11)
    y1, y2 = rng.normal(size=7), rng.normal(size=11)
    sims = {"a": (t1, (y1 + rng.normal(0, 0.03, (4, 7)))[:, None, :]),
            "b": (t2, (y2 + rng.normal(0, 0.01, (4, 11)))[:, None, :])}
    shared = {"kind": "estimated", "scale": 0.02, "shape": 1.5, "group": "g"}
    grouped = compute_log_likelihood(Observations([_series("a", t1, y1, shared), _series("b", t2, y2, shared)]),
                                     sims, 4)
    r = np.concatenate([sims["a"][1][:, 0] - y1, sims["b"][1][:, 0] - y2], axis=1)
    one = NoiseModel("estimated", scale=0.02, shape=1.5).log_likelihood(r, np.arange(18.0))
    np.testing.assert_allclose(grouped, one, rtol=0, atol=1e-10)
    own = {k: v for k, v in shared.items() if k != "group"}
    apart = compute_log_likelihood(Observations([_series("a", t1, y1, own), _series("b", t2, y2, own)]), sims, 4)
    assert np.all(np.abs(apart - grouped) > 0.1)


def test_a_noise_group_adds_ar1_innovations_and_log_determinants():
    from sintercal.calibration import Observations
    from sintercal.calibration.likelihood import compute_log_likelihood

    rng = np.random.default_rng(6)
    spec = {"kind": "estimated", "scale": 1.5, "shape": 1.0, "correlation": "ar1", "correlation_time_s": 0.1}
    t1, t2 = np.linspace(0, 1, 30), np.linspace(0, 1.5, 20)
    r1, r2 = rng.normal(0, 2, (3, 30)), rng.normal(0, 2, (3, 20))
    model = NoiseModel(**spec)
    (s1, d1), (s2, d2) = model.sum_of_squares(r1, t1), model.sum_of_squares(r2, t2)
    obs = Observations([_series("a", t1, np.zeros(30), {**spec, "group": "T"}),
                        _series("b", t2, np.zeros(20), {**spec, "group": "T"})])
    got = compute_log_likelihood(obs, {"a": (t1, r1[:, None, :]), "b": (t2, r2[:, None, :])}, 3)
    a, b, n, s = 1.0, 1.5 ** 2, 50, s1 + s2
    want = (a * np.log(b) - gammaln(a) + gammaln(a + n / 2) - n / 2 * np.log(2 * np.pi)
            - (a + n / 2) * np.log(b + s / 2) + d1 + d2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_a_one_curve_group_counts_its_first_member_alone():
    """Members that are one curve (copies or rescalings) enter once: the group's likelihood is its
    first member's alone, whatever the others' residuals; the sums say so."""
    from sintercal.calibration import Observations
    from sintercal.calibration.likelihood import compute_log_likelihood, counted_points, grouped_sums

    rng = np.random.default_rng(9)
    t = np.linspace(0, 1, 9)
    y = rng.normal(size=9)
    spec = {"kind": "estimated", "scale": 0.05, "shape": 1.0, "group": "g", "one_curve": True}
    obs = Observations([_series("a", t, y, spec), _series("b", t, 2 * y, spec)])
    x_a = (y + rng.normal(0, 0.05, (4, 9)))[:, None, :]
    alone = NoiseModel("estimated", scale=0.05, shape=1.0).log_likelihood(x_a[:, 0] - y, t)
    for x_b in (2 * x_a, x_a + 10.0):
        got = compute_log_likelihood(obs, {"a": (t, x_a), "b": (t, x_b)}, 4)
        np.testing.assert_allclose(got, alone, rtol=0, atol=1e-12)
    (_, s, n, _), = grouped_sums([(obs.experiments[0], x_a), (obs.experiments[1], x_a + 10.0)]).values()
    assert n == 9 and np.allclose(s, np.sum((x_a[:, 0] - y) ** 2, axis=1))
    assert counted_points(obs) == 9
    assert counted_points(Observations([_series("c", t, y, {"scale": 0.05})] + list(obs))) == 18
    other = Observations([_series("a", t, y, spec), _series("b", t, 2 * y, {**spec, "one_curve": False})])
    with pytest.raises(InputError, match="noise group 'g'.*'b'.*'a'"):
        compute_log_likelihood(other, {"a": (t, x_a), "b": (t, x_a)}, 4)
    with pytest.raises(ConfigError) as e:
        NoiseModel("estimated", scale=0.01, one_curve=True)
    assert e.value.key == "noise.one_curve"
    with pytest.raises(ConfigError) as e:
        NoiseModel("estimated", scale=0.01, group="g", one_curve="yes")
    assert e.value.key == "noise.one_curve"


def test_noise_groups_refuse_fixed_sigma_and_differing_priors():
    from sintercal.calibration import Observations
    from sintercal.calibration.likelihood import compute_log_likelihood

    with pytest.raises(ConfigError) as e:
        NoiseModel("fixed", sigma=0.01, group="g")
    assert e.value.key == "noise.group"
    with pytest.raises(ConfigError) as e:
        NoiseModel("estimated", scale=0.01, group="  ")
    assert e.value.key == "noise.group"
    t = np.arange(3.0)
    obs = Observations([_series("a", t, np.zeros(3), {"scale": 0.01, "group": "g"}),
                        _series("b", t, np.zeros(3), {"scale": 0.02, "group": "g"})])
    with pytest.raises(InputError, match="noise group 'g'.*'b'.*'a'"):
        compute_log_likelihood(obs, {"a": (t, np.zeros((1, 1, 3))), "b": (t, np.zeros((1, 1, 3)))}, 1)


def test_sigma_drawn_given_residuals_is_the_inverse_gamma_posterior():
    """sigma^2 | S ~ InvGamma(a + n/2, a scale^2 + S/2): its mean and a quantile, to MC error."""
    noise = NoiseModel("estimated", scale=0.01, shape=1.0)
    s, n = 0.02, 40
    v = noise.draw_sigma_given(np.full(200_000, s), n, np.random.default_rng(7)) ** 2
    post = stats.invgamma(1.0 + n / 2, scale=1e-4 + s / 2)
    assert np.mean(v) == pytest.approx(post.mean(), rel=0.01)
    assert np.quantile(v, 0.9) == pytest.approx(post.ppf(0.9), rel=0.01)
    assert np.all(NoiseModel("fixed", sigma=0.3).draw_sigma_given(np.ones(3), 5, None) == 0.3)


def test_ar1_break_makes_the_segments_independent():
    """With a break, the AR(1) likelihood is the multivariate normal whose covariance has no
    correlation across it (two independent OU blocks), to 1e-10; a 15 K jump across 1 us then
    costs what any residual does instead of one innovation ~ 15 K / sqrt(2 dt / tau)."""
    t = np.array([0.0, 0.1, 0.15, 0.4, 0.4 + 1e-6, 0.6, 1.0])
    tau, sigma = 0.2, 0.7
    cov = sigma ** 2 * np.exp(-np.abs(t[:, None] - t[None, :]) / tau)
    after = t > 0.4
    cov[np.ix_(after, ~after)] = 0.0
    cov[np.ix_(~after, after)] = 0.0
    r = np.random.default_rng(8).multivariate_normal(np.zeros(t.size), cov, size=3)
    noise = NoiseModel("fixed", sigma=sigma, correlation="ar1", correlation_time_s=tau, correlation_breaks_s=[0.4])
    want = stats.multivariate_normal(np.zeros(t.size), cov).logpdf(r)
    np.testing.assert_allclose(noise.log_likelihood(r, t), want, rtol=0, atol=1e-10)
    jump = np.where(after, 0.0, 15.0)[None]
    unbroken = NoiseModel("estimated", scale=1.5, correlation="ar1", correlation_time_s=tau)
    broken = NoiseModel("estimated", scale=1.5, correlation="ar1", correlation_time_s=tau, correlation_breaks_s=[0.4])
    assert unbroken.sum_of_squares(jump, t)[0][0] > 1e7 and broken.sum_of_squares(jump, t)[0][0] < 1e3
    assert list(unbroken.close_steps(t)) == [3] and broken.close_steps(t).size == 0
    assert effective_points(t, "ar1", 1e6, (0.4,)) == pytest.approx(2.0, rel=1e-5)  # two constant blocks


def test_ar1_break_settings_refused_with_key():
    for bad in ([float("nan")], "0.8", [True]):
        with pytest.raises(ConfigError) as e:
            NoiseModel("estimated", scale=1.0, correlation="ar1", correlation_time_s=0.1, correlation_breaks_s=bad)
        assert e.value.key == "noise.correlation_breaks_s"
    with pytest.raises(ConfigError, match="correlation ar1"):
        NoiseModel("estimated", scale=1.0, correlation_breaks_s=[0.8])


def test_stable_argsort_is_numpys_stable_permutation():
    """The weighted quantiles sort each parameter and each curve's time column of the pooled
    samples: the faster sort gives numpy's stable permutation exactly (so the cumulative weights
    and every quantile keep their bits), with runs of ties, signed zeros, infinities, NaNs,
    integers and arrays of every small size."""
    from sintercal.calibration.posterior import stable_argsort

    rng = np.random.default_rng(8)
    cases = [np.array([]), np.array([1.0]), np.array([2.0, 2.0]), np.array([3.0, 1.0]), np.full(500, 0.7),
             np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0]), np.array([np.inf, 1.0, -np.inf, np.inf, 1.0]),
             np.array([np.nan, 1.0, np.nan, 0.5, 1.0]), rng.integers(0, 5, size=300)]
    for n in (10, 1000, 60_000):
        x = rng.normal(size=n)
        x[: n // 5] = np.round(x[: n // 5], 1)  # a fifth of the values in runs of ties
        cases += [x, np.sort(x), np.sort(x)[::-1].copy(), x[::3]]
    for x in cases:
        assert np.array_equal(stable_argsort(x), np.argsort(x, kind="stable")), x[:8]
