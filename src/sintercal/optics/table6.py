"""The paper's Table 6 (PS, E_in = 19–27 µJ): absorbed energy e_abs·E_in, against our traced curve."""

from __future__ import annotations

import numpy as np

from .fit import AbsorptionFit

#: Paper Table 6: irradiated energy (µJ) and the absorbed fraction it reports (%).
PAPER_TABLE6 = {"irradiated_energy_uJ": np.array([27.0, 25.0, 23.0, 21.0, 19.0]),
                "absorbed_energy_uJ": np.array([25.3, 23.4, 21.5, 19.5, 17.6]),
                "e_abs_percent": np.array([93.7, 93.6, 93.4, 92.9, 92.6])}


def implied_overlap(fit: AbsorptionFit, e_total: float, r_from: float = 0.2, n: int = 8001) -> float:
    """Largest r ≥ ``r_from`` at which the fitted total equals ``e_total`` (NaN if never)."""
    r = np.linspace(r_from, 1.0, n)
    e1, e2 = fit.evaluate(r)
    d = e1 + e2 - e_total
    idx = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]
    if idx.size == 0:
        return float("nan")
    i = idx[-1]
    return float(r[i] - d[i] * (r[i + 1] - r[i]) / (d[i + 1] - d[i]))


def table6_comparison(fit: AbsorptionFit) -> dict[str, np.ndarray]:
    """Columns comparing the paper's Table 6 with the PS curve ``fit`` (total of both particles).

    The paper does not say at which overlap it evaluated e_abs; we give our value at first contact
    (r = 0), at the peak, at full coalescence (r = 1) and the overlap at which our curve reproduces
    the paper's fraction (largest root for r ≥ 0.2).
    """
    e_in = PAPER_TABLE6["irradiated_energy_uJ"]
    paper = PAPER_TABLE6["e_abs_percent"] / 100.0
    grid, f1, f2 = fit.tabulate(4001)
    tot = f1 + f2
    e0 = float(np.sum(fit.evaluate(np.array([0.0]))))
    e1 = float(np.sum(fit.evaluate(np.array([1.0]))))
    peak = float(tot.max())
    ones = np.ones_like(e_in)
    return {
        "irradiated_energy_uJ": e_in,
        "paper_e_abs": paper,
        "paper_absorbed_energy_uJ": PAPER_TABLE6["absorbed_energy_uJ"],
        "paper_e_abs_times_e_in_uJ": paper * e_in,
        "e_abs_contact": e0 * ones, "absorbed_energy_contact_uJ": e0 * e_in,
        "e_abs_peak": peak * ones, "absorbed_energy_peak_uJ": peak * e_in,
        "e_abs_coalesced": e1 * ones, "absorbed_energy_coalesced_uJ": e1 * e_in,
        "implied_overlap_ratio": np.array([implied_overlap(fit, p) for p in paper]),
    }
