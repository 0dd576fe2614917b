"""Tabular views of a run (pandas DataFrames) for the CSV outputs users review.

Headers are snake_case; parameter columns carry their unit as a suffix (``k1_n_per_m``). Write
with ``df.to_csv(path, index=False, float_format="%.17g")`` for float64 round-trip precision.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd


def column_name(name: str, unit: str = "") -> str:
    """``name`` plus a snake_case unit suffix, e.g. ``("C1", "1/(Pa*s)") -> "c1_1_per_pa_s"``."""
    u = unit.replace("/", " per ").replace("*", " ").replace("^", "")
    u = re.sub(r"[^0-9a-zA-Z]+", "_", u).strip("_").lower()
    base = re.sub(r"[^0-9a-zA-Z]+", "_", name).strip("_").lower()
    return f"{base}_{u}" if u else base


def iterations_table(records) -> pd.DataFrame:
    """One row per analysed iteration: sigma, ESS vs target, components, convergence, seeds."""
    rows = []
    for r in records:
        if not r.analysed:
            continue
        rows.append({"iteration": r.iteration, "n_samples": r.n_samples,
                     "n_failed": int(np.sum(~np.isfinite(r.chi2))), "sigma": r.sigma,
                     "ess": r.ess, "ess_target": r.ess_target, "ess_reachable": r.reachable,
                     # Gaussians of the generating proposal, defensive copies included
                     "proposal_gaussians": r.n_components, "converged": r.converged,
                     "root_seed": r.root_seed, "random_state": r.random_state})
    return pd.DataFrame(rows)


def posterior_table(space, record) -> pd.DataFrame:
    """One row per parameter: mean, std, q05, q50, q95, best, mean_se, at_bound."""
    post = record.posterior
    return pd.DataFrame({
        "parameter": list(space.names), "unit": list(space.units), "scale": list(space.scales),
        "mean": post.mean, "std": post.std, "q05": post.q05, "q50": post.q50, "q95": post.q95,
        "best": post.best, "mean_se": post.mean_se,
        "at_bound": [n in post.at_bound for n in space.names]})


def samples_table(space, records) -> pd.DataFrame:
    """Every simulated sample: iteration, index, parameters (unit-suffixed), misfit, weight.

    ``weight`` is the sample's pooled weight in the last analysed iteration's posterior.
    """
    done = [r for r in records if r.analysed]
    if not done:
        return pd.DataFrame()
    theta = np.concatenate([r.samples for r in done])
    frame = {"iteration": np.concatenate([np.full(r.n_samples, r.iteration) for r in done]),
             "sample": np.concatenate([np.arange(r.n_samples) for r in done])}
    for j, (name, unit) in enumerate(zip(space.names, space.units)):
        frame[column_name(name, unit)] = theta[:, j]
    frame["chi2"] = np.concatenate([r.chi2 for r in done])
    frame["weight"] = done[-1].weights
    return pd.DataFrame(frame)
