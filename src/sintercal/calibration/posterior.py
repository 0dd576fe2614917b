"""Final posterior: deterministic-mixture importance weights over all iterations.

Every iteration k drew N_k samples from its own proposal q_k (q_0 = the uniform initial design).
Pooling them, the balance-heuristic weight of sample i at noise level sigma is

    w_i ∝ prior(u_i) L_sigma(theta_i) / sum_k (N_k / N_tot) q_k(u_i),

(all densities in unit coordinates, where the prior is 1 on the box). Unlike GrainLearning's loop,
which never divides by the proposal and so compounds iterations like tempering, this is a consistent
estimate of the posterior at sigma.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .proposal import log_proposal_densities, proposal_free_part
from .weights import logsumexp, effective_sample_size, normalize_log_weights


class BoundPileUpWarning(UserWarning):
    """Posterior mass piles up against a parameter bound: widen the box."""


@dataclass
class PosteriorSummary:
    """Weighted posterior statistics in physical units (arrays of shape (p,)).

    ``best`` is the evaluated sample with the largest prior x likelihood (the most probable one);
    ``mean_se`` the Monte-Carlo standard error of ``mean`` (delta method for self-normalised
    importance sampling), ``q05_se`` .. ``q95_se`` those of the quantiles (:func:`quantile_se`);
    ``at_bound`` the names of parameters with mass piled against a bound.
    """

    names: tuple
    mean: np.ndarray
    std: np.ndarray
    q05: np.ndarray
    q50: np.ndarray
    q95: np.ndarray
    best: np.ndarray
    mean_se: np.ndarray
    var_se: np.ndarray
    q05_se: np.ndarray
    q50_se: np.ndarray
    q95_se: np.ndarray
    ess: float
    n_total: int
    at_bound: tuple = field(default=())

    ARRAYS = ("mean", "std", "q05", "q50", "q95", "best", "mean_se", "var_se", "q05_se",
              "q50_se", "q95_se")

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.ARRAYS}
        d.update(names=list(self.names), ess=self.ess, n_total=self.n_total,
                 at_bound=list(self.at_bound))
        return d


def stable_argsort(x) -> np.ndarray:
    """``np.argsort(x, kind="stable")`` of a 1-d array, the same permutation (a stable order is
    unique), computed as an unstable sort whose runs of equal values are then put in index
    order: the introsort and a sort of the tied positions' integer keys take about half the
    time of the merge sort on the pooled samples of a long run, where about a sixth of a
    curve's values tie (at a bound, before contact)."""
    x = np.asarray(x)
    n = x.size
    order = np.argsort(x)
    if n < 2 or n > 2**31:
        return order if n < 2 else np.argsort(x, kind="stable")
    xs = x[order]
    if xs.dtype.kind == "f" and np.isnan(xs[-1]):  # NaNs sort last, unordered: not runs of ==
        return np.argsort(x, kind="stable")
    tie = xs[1:] == xs[:-1]
    if not tie.any():
        return order
    starts = np.concatenate([[True], ~tie])  # a run of equal values begins here
    in_run = ~starts
    in_run[:-1] |= tie  # the positions of the runs of two or more
    pos = np.flatnonzero(in_run)
    key = np.cumsum(starts)[pos].astype(np.int64) * n + order[pos]
    order[pos] = np.sort(key) % n
    return order


class WeightedCdf:
    """The weighted empirical CDF of samples ``x[N]`` with weights ``w[N]`` (midpoint rule), sorted
    once: every quantile and quantile error of one parameter reads the same sort."""

    def __init__(self, x, w):
        order = stable_argsort(x)
        xs, ws = x[order], w[order]
        keep = ws > 0
        self.x, self.w = x, w
        self.sorted = xs[keep]
        ws = ws[keep]
        self.cdf = (np.cumsum(ws) - 0.5 * ws) / ws.sum()

    def quantiles(self, q) -> np.ndarray:
        """Quantiles ``q`` (linear between the midpoints)."""
        return np.interp(q, self.cdf, self.sorted)

    def quantile_se(self, p, width=0.025) -> float:
        """Monte-Carlo standard error of the ``p``-quantile.

        The self-normalised importance-sampling variance of the CDF at the quantile,
        ``sum w_i^2 (1{x_i <= q} - p)^2``, over the density there squared; the density is the
        inverse slope of the quantile function over ``p ± width``.
        """
        q = self.quantiles([p])[0]
        lo, hi = self.quantiles([max(p - width, 0.0), min(p + width, 1.0)])
        if hi <= lo:
            return 0.0
        density = (min(p + width, 1.0) - max(p - width, 0.0)) / (hi - lo)
        var_cdf = float(np.sum(self.w ** 2 * ((self.x <= q) - p) ** 2))
        return float(np.sqrt(var_cdf) / density)


def weighted_quantiles(x, w, q) -> np.ndarray:
    """Quantiles ``q`` of samples ``x[N]`` with weights ``w[N]`` (midpoint-rule CDF, linear)."""
    return WeightedCdf(x, w).quantiles(q)


def quantile_se(x, w, p, width=0.025) -> float:
    """Monte-Carlo standard error of the weighted ``p``-quantile of samples ``x[N]``
    (:meth:`WeightedCdf.quantile_se`)."""
    return WeightedCdf(x, w).quantile_se(p, width)


class ProposalDensities:
    """Memo of each proposal's ``log q_j`` at the pooled samples, for the weights' denominator.

    Every analysis needs every proposal so far at every pooled sample: recomputed, that is
    k^2 blocks at iteration k (most of a long run's time); memoised, each proposal's row is
    extended by the new samples' block and only the new proposal gets a row of its own. A row is
    extended only while the same space, proposal and leading sample objects ask for it, and its
    values equal a fresh evaluation bit for bit: the density of a row does not depend on the
    rows evaluated with it.
    """

    def __init__(self):
        self._rows = {}
        self._free_parts = {}  # id of a block of samples -> (the block, its proposal_free_part)

    @classmethod
    def from_history(cls, space, history) -> "ProposalDensities":
        """A memo holding every proposal's row at the samples of the analysed iterations
        ``history`` (0 .. k-1, in order), rebuilt from what each of them stored of the rows
        (:meth:`increment`), so that a process that reads the iterations from files (the cluster
        path's analysis job) evaluates only the new iteration's block and proposal. Empty (every
        row evaluated afresh) when an iteration stored none."""
        memo = cls()
        history = sorted(history, key=lambda h: h.iteration)
        parts = [h.densities for h in history]
        if not history or any(p is None for p in parts) or [h.iteration for h in history] != list(range(len(history))):
            return memo
        samples = [h.samples for h in history]
        for j, h in enumerate(history):
            row = np.concatenate([parts[j]["row"], *(parts[i]["block"][j] for i in range(j, len(history)))])
            if row.size != sum(len(x) for x in samples):
                return cls()  # not this history's rows: evaluate afresh
            memo._rows[j] = (space, h.proposal, list(samples), row)
        return memo

    def increment(self, iteration: int, n_new: int) -> dict:
        """What iteration ``iteration`` (its ``n_new`` samples last) adds to the rows, for
        :meth:`from_history`: ``block[iteration + 1, n_new]``, every proposal 0 .. iteration at
        the new samples, and ``row[N_before]``, the new proposal at the earlier samples."""
        block = np.stack([self._rows[j][3][-n_new:] for j in range(iteration + 1)])
        return {"block": block, "row": self._rows[iteration][3][:-n_new]}

    def rows(self, space, samples, proposals) -> list:
        """``log q_j`` of each of ``proposals`` at every sample of ``samples`` (a list of
        iterations' arrays). A proposal new to the memo is evaluated at all blocks at once; the
        ones it holds, at the blocks their rows lack, all of them at a block together."""
        covered = []
        for j, proposal in enumerate(proposals):
            hit = self._rows.get(j)
            n = 0
            if hit is not None and hit[0] is space and hit[1] is proposal and len(hit[2]) <= len(samples):
                n = len(hit[2]) if all(a is b for a, b in zip(hit[2], samples)) else 0
            covered.append(n)
        parts = [[self._rows[j][3]] if n else [] for j, n in enumerate(covered)]
        fresh = [j for j, n in enumerate(covered) if n == 0]
        if fresh:
            free = [self._free_part(space, b) for b in samples]
            whole = tuple(np.concatenate(part) for part in zip(*free))
            values = log_proposal_densities(space, [proposals[j] for j in fresh], np.concatenate(samples), whole)
            for j, v in zip(fresh, values):
                parts[j].append(v)
        for b, block in enumerate(samples):
            extended = [j for j, n in enumerate(covered) if 0 < n <= b]
            if extended:
                values = log_proposal_densities(space, [proposals[j] for j in extended], block,
                                                self._free_part(space, block))
                for j, v in zip(extended, values):
                    parts[j].append(v)
        out = []
        for j, proposal in enumerate(proposals):
            values = np.concatenate(parts[j])
            self._rows[j] = (space, proposal, list(samples), values)
            out.append(values)
        return out

    def _free_part(self, space, block):
        """:func:`~.proposal.proposal_free_part` of a block of samples, computed once for all
        the proposals evaluated at it (the same values as each computing its own)."""
        hit = self._free_parts.get(id(block))
        if hit is None or hit[0] is not block or hit[1] is not space:
            hit = (block, space, proposal_free_part(space, block))
            self._free_parts[id(block)] = hit
        return hit[2]


def log_mixture_density(space, samples, proposals, memo: ProposalDensities | None = None):
    """``log sum_k (N_k / N_tot) q_k(u_i)`` at the pooled samples (unit coordinates).

    Parameters
    ----------
    space : ParameterSpace
    samples : list of numpy.ndarray, each (N_k, p)
        Physical samples of each iteration.
    proposals : list of (Mixture or None)
        The proposal that generated each iteration (None: uniform initial design).
    memo : ProposalDensities, optional
        Densities of earlier calls with the same leading iterations (the same values, computed
        once).

    Because the uniform initial design is one of the components, ``prior / q_mix`` is bounded by
    ``N_tot / N_0`` for a box prior: pooled weights never blow up in a proposal's thin tail. A
    population prior (normal effects of a calibrated spread) is not bounded on the box, so that
    bound does not hold for it.
    """
    n_k = np.array([len(s) for s in samples], dtype=float)
    if memo is None:
        theta = np.concatenate(samples)
        rows = log_proposal_densities(space, proposals, theta)
    else:
        rows = memo.rows(space, samples, proposals)
    return logsumexp(np.stack(rows) + np.log(n_k / n_k.sum())[:, None], axis=0)


def deterministic_mixture_log_weights(space, samples, proposals, log_likelihood):
    """Unnormalised log weights ``log prior + log L - log q_mix`` of the pooled samples.

    ``log_likelihood`` (N_tot,) is evaluated at the common sigma (-inf for failed samples).
    """
    theta = np.concatenate(samples)
    return (space.log_prior(theta) + log_likelihood
            - log_mixture_density(space, samples, proposals))


def summarize(space, theta, log_w, log_target, pileup_edge=0.02, pileup_mass=0.25,
              warn=True) -> PosteriorSummary:
    """Posterior statistics from pooled samples.

    Parameters
    ----------
    theta : numpy.ndarray, shape (M, p)
    log_w : numpy.ndarray, shape (M,)
        Unnormalised log importance weights.
    log_target : numpy.ndarray, shape (M,)
        log prior + log likelihood (selects the most probable sample).
    pileup_edge, pileup_mass : float
        Warn when more than ``pileup_mass`` of the weight lies within ``pileup_edge`` (unit
        coordinates) of a bound; a flat posterior puts only ``2 * pileup_edge`` there.
    """
    w = normalize_log_weights(log_w)
    mean = w @ theta
    dev = theta - mean
    var = w @ dev ** 2
    cdfs = [WeightedCdf(theta[:, j], w) for j in range(space.dim)]
    q = np.stack([c.quantiles([0.05, 0.5, 0.95]) for c in cdfs], axis=1)
    mean_se = np.sqrt(w ** 2 @ dev ** 2)
    q_se = np.array([[c.quantile_se(p) for c in cdfs] for p in (0.05, 0.5, 0.95)])
    var_se = np.sqrt(w ** 2 @ (dev ** 2 - var) ** 2)
    u = space.to_unit(theta)
    near = w @ ((u < pileup_edge) | (u > 1 - pileup_edge))
    at_bound = tuple(n for n, m in zip(space.names, near) if m > pileup_mass)
    if at_bound and warn:
        warnings.warn(f"posterior mass piles up against a bound for {list(at_bound)} "
                      f"(fractions {np.round(near, 3).tolist()}): widen the bounds",
                      BoundPileUpWarning, stacklevel=2)
    return PosteriorSummary(tuple(space.names), mean, np.sqrt(var), q[0], q[1], q[2],
                            theta[int(np.argmax(log_target))].copy(), mean_se, var_se,
                            q_se[0], q_se[1], q_se[2], effective_sample_size(w), len(theta),
                            at_bound)
