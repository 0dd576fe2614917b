"""Posterior-predictive bands: weighted quantiles of the simulated curves on the data's times."""

from __future__ import annotations

import numpy as np

from .likelihood import interpolate_curves
from .posterior import weighted_quantiles


def posterior_predictive(observations, records, quantiles=(0.05, 0.5, 0.95)) -> dict:
    """Weighted quantile curves of the pooled simulations under the latest posterior.

    Parameters
    ----------
    observations : Observations
    records : sequence of IterationRecord
        The analysed iterations (with their simulations); the last one's pooled weights are used.
    quantiles : sequence of float

    Returns
    -------
    dict
        ``{experiment: array[len(quantiles), d, T]}`` on the experiment's times; failed samples
        (weight 0) are ignored.
    """
    done = [r for r in records if r.analysed]
    if not done:
        raise ValueError("no analysed iteration")
    w = done[-1].weights
    out = {}
    for exp in observations:
        x = np.concatenate([interpolate_curves(*r.simulations[exp.name], exp.times)
                            for r in done])  # (N_tot, d, T)
        ok = w > 0
        xs, ws = x[ok], w[ok]
        q = np.empty((len(quantiles),) + x.shape[1:])
        for j in range(x.shape[1]):
            for t in range(x.shape[2]):
                q[:, j, t] = weighted_quantiles(xs[:, j, t], ws, quantiles)
        out[exp.name] = q
    return out
