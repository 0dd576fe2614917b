"""Evidence: the stated Monte-Carlo error between proposals, and the evidence of a subset of the
series (the necks alone) from one run's samples, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from sintercal.calibration import Experiment, IterativeFilter, ParameterSpace
from sintercal.calibration.summary import subset_log_evidence
from sintercal.calibration.tempering import batch_error, iteration_log_evidence


def _conjugate_log_z(x, y, sigma, volume):
    A = np.stack([np.ones_like(x), x], axis=1)
    cov = sigma ** 2 * np.linalg.inv(A.T @ A)
    mean = np.linalg.solve(A.T @ A, A.T @ y)
    resid = y - A @ mean
    return float(-np.log(volume) - 0.5 * len(x) * np.log(2 * np.pi * sigma ** 2)
                 - 0.5 * resid @ resid / sigma ** 2 + 0.5 * np.linalg.slogdet(2 * np.pi * cov)[1])


def test_the_evidence_of_one_series_from_a_run_on_two():
    """Two series of one straight line (a flat prior on a box): the run's evidence is the
    closed form on both, and the subset estimate from the same samples is the closed form on the
    first alone, each within 3 stated errors."""
    rng = np.random.default_rng(9)
    x1, x2 = np.linspace(0, 1, 10), np.linspace(0.2, 1.4, 8)
    s1, s2 = 0.05, 0.08
    y1 = 0.4 + 1.3 * x1 + rng.normal(0, s1, x1.size)
    y2 = 0.4 + 1.3 * x2 + rng.normal(0, s2, x2.size)
    space = ParameterSpace([{"name": "a", "lower": -1.0, "upper": 2.0},
                            {"name": "b", "lower": -1.0, "upper": 4.0}])
    obs = [Experiment("one", x1, ("y",), y1, noise={"kind": "fixed", "sigma": s1}),
           Experiment("two", x2, ("y",), y2, noise={"kind": "fixed", "sigma": s2})]

    def model(theta):
        return {name: (x, (theta[:, :1] + theta[:, 1:] * x[None])[:, None, :])
                for name, x in (("one", x1), ("two", x2))}

    recs = IterativeFilter(space, obs, {"n_samples": 200, "max_num_components": 1,
                                        "posterior_ess": 400}, seed=2).run(model, 30)
    last = [r for r in recs if r.analysed][-1]
    assert last.converged
    # both series: the joint closed form (weights 1/sigma^2 make it one weighted regression)
    x, y = np.r_[x1, x2], np.r_[y1, y2]
    w = np.r_[np.full(x1.size, 1 / s1), np.full(x2.size, 1 / s2)]
    A = np.stack([np.ones_like(x), x], axis=1) * w[:, None]
    b = y * w
    cov = np.linalg.inv(A.T @ A)
    mean = cov @ A.T @ b
    resid = b - A @ mean
    joint = float(-np.log(15.0) - 0.5 * x.size * np.log(2 * np.pi) - np.sum(np.log(1 / w))
                  - 0.5 * resid @ resid + 0.5 * np.linalg.slogdet(2 * np.pi * cov)[1])
    assert abs(last.log_evidence - joint) < 3 * last.log_evidence_se, (last.log_evidence, joint)
    value, error = subset_log_evidence(space, recs, [obs[0]])
    exact = _conjugate_log_z(x1, y1, s1, 15.0)
    assert 0 < error < 0.2
    assert abs(value - exact) < 3 * error, (value, exact, error)


def test_batch_error_is_the_spread_of_the_iterations_estimates():
    assert np.isnan(batch_error([1.0]))
    assert batch_error([1.0, 1.2, 0.8, 1.0]) == pytest.approx(np.std([1.0, 1.2, 0.8, 1.0], ddof=1) / 2)
    # one iteration's estimate: its samples under its own proposal (a uniform one: the mean L)
    ll = np.log([1.0, 3.0, 2.0])
    assert iteration_log_evidence(np.zeros(3), np.zeros(3), ll) == pytest.approx(np.log(2.0))
