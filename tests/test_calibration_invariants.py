"""Invariants of the filter and the resume guarantee.

Invariants (docs/calibration.md "Verification"): the ESS within 0.01 of its target when the bracket
allows; exactly N samples strictly inside the bounds every iteration; the same seed gives
bit-identical results for any number of cores; no NaN for sigma down to 1e-8; a weight vector
dominated by one sample neither crashes nor returns fewer than N samples.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from sintercal.calibration import (IterativeFilter, analyse, draw_samples, fit_proposal,
                                   initial_samples, propose, solve_sigma, start)
from sintercal.calibration.sigma import log_ess

sys.path.insert(0, str(Path(__file__).parent / "data" / "calibration"))
import toy  # noqa: E402
from toy import assert_identical as _assert_identical  # noqa: E402

SETTINGS = {"likelihood": "grainlearning", "n_samples": 40, "max_num_components": 2}


def _run(n_iter=5, seed=0, store=None, settings=SETTINGS, model=toy.model):
    f = IterativeFilter(toy.space(), toy.observations(), settings, seed=seed)
    f.run(model, n_iter, store=store)
    return f.records


@pytest.fixture(scope="module")
def toy_run():
    return _run()


def test_ess_hits_target_every_iteration(toy_run):
    ess = [r.ess for r in toy_run if r.analysed]
    assert len(ess) == 5
    assert np.all(np.abs(np.array(ess) - 0.3) <= 0.01), ess
    assert all(r.reachable for r in toy_run if r.analysed)


def test_exactly_n_samples_strictly_inside_every_iteration(toy_run):
    space = toy.space()
    assert len(toy_run) == 6  # five analysed plus the proposed next iteration
    for r in toy_run:
        assert r.samples.shape == (40, 3)
        assert np.all(space.inside(r.samples))
        assert np.all((r.samples > space.lower) & (r.samples < space.upper))
        assert np.all(np.isfinite(r.log_proposal))


def test_toy_posterior_recovers_truth(toy_run):
    post = toy_run[-2].posterior
    assert np.all((post.q05 < toy.TRUTH) & (toy.TRUTH < post.q95)), (post.q05, post.q95)
    assert np.all(np.abs(post.mean / toy.TRUTH - 1) < 0.05), post.mean
    assert np.nanmin(toy_run[-2].chi2) < 0.1 * np.nanmin(toy_run[0].chi2)
    assert np.all((post.q05 <= post.q50) & (post.q50 <= post.q95))
    assert toy_run[-2].sigma < toy_run[0].sigma


def test_same_seed_bit_identical_and_core_count_independent(toy_run):
    _assert_identical(toy_run, _run())
    with threadpool_limits(limits=2):  # BLAS with 2 threads outside the (pinned) mixture fit
        _assert_identical(toy_run, _run())
    other = _run(seed=1)
    assert not np.array_equal(other[0].samples, toy_run[0].samples)


def test_initial_samples_scrambled_exact_n_inside():
    space = toy.space()
    for design in ("halton", "sobol"):
        th = initial_samples(space, 37, 5, design)
        assert th.shape == (37, 3) and np.all(space.inside(th))
        assert not np.any(np.all(np.isclose(space.to_unit(th), 0.0, atol=1e-9), axis=1))
    np.testing.assert_array_equal(initial_samples(space, 10, 5), initial_samples(space, 10, 5))
    u = space.to_unit(initial_samples(space, 512, 0))
    assert np.all(np.abs(u.mean(axis=0) - 0.5) < 0.01)  # uniform in unit (log for b) coords


def test_sigma_solver_hits_target_tiny_scales_and_no_nan():
    chi2 = np.random.default_rng(3).chisquare(10, size=80)
    ref = solve_sigma(chi2, ess_target=0.3).sigma
    for scale in (1e-14, 1e-8, 1.0, 1e8):  # sigma scales exactly with the misfit
        sol = solve_sigma(scale * chi2, ess_target=0.3)
        assert abs(sol.ess - 0.3) < 1e-6 and np.isfinite(sol.sigma)
        assert sol.sigma == pytest.approx(scale * ref, rel=1e-6)


def test_sigma_solver_picks_sharpening_root_with_proposal_correction():
    """With 1/q the ESS is not monotone in sigma; the smaller-sigma root must be chosen."""
    rng = np.random.default_rng(0)
    z = rng.standard_normal(200)
    chi2 = 4.0 * z ** 2          # L ∝ exp(-z^2 / (2 sigma / 4))
    base = 0.5 * z ** 2          # 1/q for q = N(0, 1)
    sol = solve_sigma(chi2, base, ess_target=0.3)
    grid = np.log(sol.sigma) + np.linspace(-3, 0, 50)
    assert np.all(np.exp(log_ess(grid[:-1], chi2 - chi2.min(), base)) < 0.3 + 1e-9)
    assert abs(sol.ess - 0.3) < 1e-6


def test_sigma_unreachable_target_warns():
    with pytest.warns(UserWarning, match="unreachable"):
        sol = solve_sigma(np.arange(10.0), np.r_[20.0, np.zeros(9)], ess_target=0.5)
    assert not sol.reachable and sol.ess < 0.5


def test_one_sample_dominant_weights():
    space = toy.space()
    theta = initial_samples(space, 40, 0)
    w = np.zeros(40)
    w[7] = 1.0
    mix = fit_proposal(space.to_normalized(theta), w, max_num_components=2,
                       defensive_fraction=0.0)
    assert mix.n_components == 1
    np.testing.assert_allclose(mix.means[0], space.to_normalized(theta[7:8])[0])
    mix = fit_proposal(space.to_normalized(theta), w, max_num_components=2)  # default: defensive
    np.testing.assert_allclose(mix.weights, [0.9, 0.1])
    np.testing.assert_allclose(mix.covariances[1], 4.0 * mix.covariances[0])
    draws = draw_samples(space, mix, 40, np.random.default_rng(0))
    assert draws.shape == (40, 3) and np.all(space.inside(draws))
    # Through the step API: a tiny known sigma makes one sample dominate.
    obs = toy.observations()
    settings = {"likelihood": "grainlearning", "n_samples": 40, "sigma_fixed": 1e-9}
    from sintercal.calibration import FilterSettings
    s = FilterSettings.from_dict(settings)
    rec = analyse(space, obs, s, start(space, s, 0), toy.model(theta))
    assert rec.weights.max() > 0.999 and np.all(np.isfinite(rec.weights))
    nxt = propose(space, s, rec)
    assert nxt.samples.shape == (40, 3) and np.all(space.inside(nxt.samples))


def test_few_distinct_points_fewer_components():
    space = toy.space()
    theta = initial_samples(space, 40, 0)
    w = np.zeros(40)
    w[:5] = 0.2  # 5 distinct points < 2 * (p + 1): one full component only
    z = space.to_normalized(theta)
    assert fit_proposal(z, w, max_num_components=3, defensive_fraction=0).n_components == 1
    w = np.full(40, 1 / 40)  # 40 effective samples >= 2 * 2 * (p + 1): two components allowed
    assert fit_proposal(z, w, max_num_components=2, defensive_fraction=0).n_components == 2


def test_resume_identical_to_uninterrupted(tmp_path, toy_run):
    _run(2, store=tmp_path / "a.h5")
    _assert_identical(toy_run, _run(5, store=tmp_path / "a.h5"))


def test_resume_after_crash_in_model(tmp_path, toy_run):
    calls = []

    def flaky(theta):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("cluster node died")
        return toy.model(theta)

    with pytest.raises(RuntimeError):
        _run(5, store=tmp_path / "b.h5", model=flaky)
    n_before = len(calls)
    resumed = _run(5, store=tmp_path / "b.h5", model=flaky)
    _assert_identical(toy_run, resumed)
    assert len(calls) - n_before == 3  # only iterations 2, 3, 4 were simulated again


def test_an_analysis_that_fails_keeps_its_simulations(tmp_path, toy_run, monkeypatch):
    """Simulations are written once, with their analysis; when the analysis raises (a bug, an
    interrupt) they are written alone first, so the resumed run does not simulate them again."""
    import sintercal.calibration.filter as filter_module
    from sintercal.calibration import DirectoryStore

    calls, analyses = [], []
    real = filter_module.analyse

    def counted(theta):
        calls.append(1)
        return toy.model(theta)

    def failing_third(*args, **kwargs):
        analyses.append(1)
        if len(analyses) == 3:
            raise KeyboardInterrupt  # what a kill signal becomes
        return real(*args, **kwargs)

    monkeypatch.setattr(filter_module, "analyse", failing_third)
    with pytest.raises(KeyboardInterrupt):
        _run(5, store=tmp_path / "c", model=counted)
    kept = DirectoryStore(tmp_path / "c").read()
    assert [r.analysed for r in kept] == [True, True, False]
    assert kept[2].simulations is not None
    monkeypatch.setattr(filter_module, "analyse", real)
    n_before = len(calls)
    _assert_identical(toy_run, _run(5, store=tmp_path / "c", model=counted))
    assert len(calls) - n_before == 2  # iterations 3 and 4 only: 2's simulations were kept

def test_failed_samples_get_zero_weight_in_a_run():
    def sometimes_fails(theta):
        out = toy.model(theta)
        out["toy"][1][::7] = np.nan
        return out

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        recs = _run(2, model=sometimes_fails)
    assert any("failed" in str(c.message) for c in caught)
    for k, r in enumerate(recs[:2]):
        assert np.array_equal(np.flatnonzero(np.isnan(r.chi2)), np.arange(0, 40, 7))
        pooled_chi2 = np.concatenate([q.chi2 for q in recs[:k + 1]])  # weights pool iterations
        assert r.weights.shape == (40 * (k + 1),)
        assert np.all(r.weights[np.isnan(pooled_chi2)] == 0)
        assert np.all(r.weights[~np.isnan(pooled_chi2)] > 0)
        assert np.isclose(r.weights.sum(), 1.0) and abs(r.ess - 0.3) <= 0.01


def test_sigma_not_capped_by_previous_iteration(toy_run):
    """sigma is solved afresh: a tiny previous sigma does not bound the next one (it may rise)."""
    import dataclasses

    from sintercal.calibration import FilterSettings
    s = FilterSettings.from_dict(SETTINGS)
    prev = dataclasses.replace(toy_run[0], sigma=1e-9)
    fresh = dataclasses.replace(toy_run[1], sigma=None, posterior=None, weights=None)
    again = analyse(toy.space(), toy.observations(), s, fresh, history=[prev])
    assert again.sigma == toy_run[1].sigma and again.sigma > 1e3 * prev.sigma


def test_one_info_line_per_iteration(caplog):
    with caplog.at_level("INFO", logger="sintercal.calibration"):
        _run(3)
    lines = [r.getMessage() for r in caplog.records if r.name == "sintercal.calibration"]
    assert len(lines) == 3
    assert lines[1].startswith("iteration 1: N=40 sigma=")
    assert "ESS=0.3000 (target 0.3000)" in lines[1] and "converged=" in lines[1]
    assert lines[1].endswith(" s")  # the iteration's wall time


def test_bit_identical_across_processes_and_thread_counts():
    import os
    import subprocess
    here = Path(__file__).parent / "data" / "calibration"
    code = f"import sys; sys.path.insert(0, {str(here)!r}); import toy; print(toy.run_digest())"
    digests = set()
    for threads in ("1", "2"):
        env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads,
                   MKL_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        digests.add(out.stdout.strip())
    assert digests == {toy.run_digest()}
