"""Next-iteration proposal: a Gaussian mixture fitted to the weighted samples.

The mixture is fitted with scikit-learn's ``BayesianGaussianMixture`` in normalised coordinates
``z = logit(u)`` (see :mod:`.space`), so draws are inside the bounds by construction. Like
GrainLearning, the weighted samples are expanded into ``expand_factor * N`` copies, but the copies
are apportioned exactly (largest remainder) instead of dropping every sample with ``w < 1/(10 N)``.
Before fitting the copies are standardised by the current ensemble's spread; the scalar
``reg_covar = covariance_floor`` then floors every component's variance at
``covariance_floor * spread^2``, so a single dominant sample yields a narrow Gaussian, not a crash.
Each fitted component is paired with a widened defensive copy. The result is kept as plain arrays
(:class:`Mixture`), never as a pickled estimator.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from sintercal.errors import ConfigError, InputError

from .weights import logsumexp

_CONTROLLER = []


def _single_thread():
    """Context pinning BLAS/OpenMP to one thread.

    The controller is built once: ``threadpool_limits()`` rescans the loaded libraries on every
    call (13 ms here, as much as the mixture fit itself).
    """
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1)


COVARIANCE_TYPES = ("full", "tied", "diag", "spherical")


@dataclass
class Mixture:
    """Gaussian mixture in normalised coordinates z.

    Attributes
    ----------
    weights : numpy.ndarray, shape (K,)
    means : numpy.ndarray, shape (K, p)
    covariances : numpy.ndarray, shape (K, p, p)
        Always stored as full matrices, whatever ``covariance_type`` was fitted.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    def __post_init__(self):
        self.weights = np.asarray(self.weights, dtype=float)
        self.means = np.atleast_2d(np.asarray(self.means, dtype=float))
        self.covariances = np.asarray(self.covariances, dtype=float).reshape(
            self.means.shape + (self.means.shape[1],))
        self._chol = np.linalg.cholesky(self.covariances)
        # each component's log weight and normalising constant, once (as the factor above)
        p = self.means.shape[1]
        with np.errstate(divide="ignore"):  # an emptied component: log weight -inf, no warning
            self._log_weights = [np.log(w) for w in self.weights]
        self._log_norms = [0.5 * (2 * np.sum(np.log(np.diag(c))) + p * np.log(2 * np.pi)) for c in self._chol]

    @property
    def n_components(self) -> int:
        return self.weights.size

    def log_pdf(self, z) -> np.ndarray:
        """Log density at ``z[M, p]`` computed from the arrays alone."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        p = z.shape[1]
        if p != self.means.shape[1]:
            raise ValueError(f"points have {p} coordinates, the mixture {self.means.shape[1]}")
        out = np.empty((self.n_components, z.shape[0]))
        for k in range(self.n_components):
            r = np.linalg.solve(self._chol[k], (z - self.means[k]).T)  # triangular; tiny p
            out[k] = self._log_weights[k] - 0.5 * np.sum(r * r, axis=0) - self._log_norms[k]
        return logsumexp(out, axis=0)

    def sample(self, m, rng) -> np.ndarray:
        """``m`` i.i.d. draws (component labels first, so the rows are not sorted by component)."""
        lab = rng.choice(self.n_components, size=m, p=self.weights)
        eps = rng.standard_normal((m, self.means.shape[1]))
        return self.means[lab] + np.einsum("mij,mj->mi", self._chol[lab], eps)

    def to_dict(self) -> dict:
        return {"weights": self.weights, "means": self.means, "covariances": self.covariances}


def apportion(w, total) -> np.ndarray:
    """Integer copies ``c_i``, ``sum c = total``, closest to ``total * w`` (largest remainder)."""
    x = np.asarray(w, dtype=float) * total
    c = np.floor(x).astype(int)
    rest = total - int(c.sum())
    if rest > 0:
        # Stable sort: ties broken by index, so the result is deterministic.
        c[np.argsort(-(x - c), kind="stable")[:rest]] += 1
    return c


def _full_covariances(gm, k, p):
    cov = gm.covariances_
    if gm.covariance_type == "full":
        return cov
    if gm.covariance_type == "tied":
        return np.repeat(cov[None], k, axis=0)
    if gm.covariance_type == "diag":
        return np.stack([np.diag(c) for c in cov])
    return np.stack([np.eye(p) * c for c in cov])  # spherical


def fit_proposal(z, w, max_num_components=2, weight_concentration_prior=None,
                 covariance_type="full", n_init=1, random_state=0, covariance_floor=1e-2,
                 expand_factor=10, max_iter=100, tol=1e-3, init_params="kmeans",
                 scale=None, n_copies=None, defensive_fraction=0.1,
                 defensive_scale=4.0) -> Mixture:
    """Fit the next proposal to weighted samples.

    Parameters
    ----------
    z : array_like, shape (N, p)
        Samples in normalised coordinates.
    w : array_like, shape (N,)
        Normalised importance weights (0 for failed samples).
    max_num_components : int
        Upper bound K on the mixture components (GrainLearning's knob). Fewer are used when there
        are fewer than ``m = p + 1`` distinct expanded points (``m = 2`` for diag/spherical) or
        fewer than ``2 m`` effective samples ``1 / sum w^2`` per component.
    weight_concentration_prior : float, optional
        Dirichlet-process concentration; default ``1 / K``.
    covariance_type : {"full", "tied", "diag", "spherical"}
    n_init : int
    random_state : int
        Seed of the mixture fit (derived per iteration by the filter).
    covariance_floor : float
        Minimum component variance relative to ``scale ** 2``, per dimension.
    expand_factor : int
        Copies per sample and unit weight (GrainLearning's expansion): ``expand_factor * N``
        copies in all, unless ``n_copies`` is given.
    scale : array_like, shape (p,), optional
        Reference spread per dimension (the filter passes the std of the current iteration's
        samples, i.e. the current proposal's spread); default: std of the positive-weight rows.
    n_copies : int, optional
        Total number of expanded copies (the filter pools all iterations and passes
        ``expand_factor * n_samples`` so the fit's cost does not grow with the iterations).
    defensive_fraction, defensive_scale : float
        Every fitted component is paired with a copy whose covariance is ``defensive_scale`` times
        larger, carrying ``defensive_fraction`` of its weight (defensive importance sampling).
        A mixture fitted to ~0.3 N effective samples often misses the orientation of a narrow
        ridge; the wide copies keep exploring it. On the linear regression (30 seeds) this cut
        the worst error of the most probable parameters from 3.5 % to 0.24 %.
    max_iter, init_params
        Passed to ``BayesianGaussianMixture``.
    tol : float
        EM convergence threshold on the variational lower bound *per expanded row* (passed as
        ``tol * n_copies``).

    Returns
    -------
    Mixture
    """
    z = np.asarray(z, dtype=float)
    w = np.asarray(w, dtype=float)
    n, p = z.shape
    if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise InputError(f"weights must be {n} finite non-negative numbers with positive sum")
    if covariance_type not in COVARIANCE_TYPES:
        raise ConfigError(f"covariance_type must be one of {COVARIANCE_TYPES}",
                          key="covariance_type", value=covariance_type)
    if int(max_num_components) < 1:
        raise ConfigError("must be >= 1", key="max_num_components", value=max_num_components)
    w = w / w.sum()
    if scale is None:
        spread = np.std(z[w > 0] if np.sum(w > 0) > 1 else z, axis=0)
    else:
        spread = np.asarray(scale, dtype=float)
    spread = np.where(spread > 0, spread, 1.0)
    center = w @ z
    copies = apportion(w, expand_factor * n if n_copies is None else int(n_copies))
    distinct = int(np.sum(copies > 0))
    per_component = p + 1 if covariance_type in ("full", "tied") else 2
    # Each component needs enough support: p + 1 distinct points for a full covariance and twice
    # that in effective samples (measured on the toy problem: K > N_eff / (2 (p + 1)) gives lumpy,
    # too narrow mixtures whose 1/q correction makes the ESS target unreachable).
    n_eff = 1.0 / np.sum(w * w)
    support = min(distinct // per_component, int(n_eff // (2 * per_component)))
    k = int(min(max_num_components, max(1, support)))
    if distinct < 2:  # one dominant sample: a floored Gaussian around it
        i = int(np.argmax(w))
        return _defensive(np.ones(1), z[i][None], np.diag(covariance_floor * spread ** 2)[None],
                          defensive_fraction, defensive_scale)
    x = (np.repeat(z, copies, axis=0) - center) / spread
    # imported here: scikit-learn costs seconds to import, and most pipeline jobs never fit a mixture
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import BayesianGaussianMixture

    gm = BayesianGaussianMixture(
        n_components=k, covariance_type=covariance_type, n_init=n_init,
        weight_concentration_prior=(1.0 / k if weight_concentration_prior is None
                                    else weight_concentration_prior),
        # BGM's lower bound is a sum over rows, so an absolute tol tightens with the number of
        # copies (GrainLearning: 1e-5 on ~800 rows, often 100 EM iterations); ``tol`` is per row
        # here, like GaussianMixture's per-sample mean log-likelihood.
        reg_covar=covariance_floor, max_iter=max_iter, tol=tol * len(x), init_params=init_params,
        random_state=random_state)
    # Single-threaded BLAS: bit-identical results whatever the core count, and ~10x faster than
    # oversubscribed threads on small matrices.
    with _single_thread(), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm.fit(x)
    keep = gm.weights_ > 1e-3  # the Dirichlet prior empties surplus components
    weights = gm.weights_[keep] / gm.weights_[keep].sum()
    cov = _full_covariances(gm, k, p)[keep]
    return _defensive(weights, center + gm.means_[keep] * spread,
                      cov * spread[None, :, None] * spread[None, None, :],
                      defensive_fraction, defensive_scale)


def _defensive(weights, means, covariances, fraction, scale) -> Mixture:
    if fraction <= 0:
        return Mixture(weights, means, covariances)
    return Mixture(np.concatenate([(1 - fraction) * weights, fraction * weights]),
                   np.concatenate([means, means]),
                   np.concatenate([covariances, scale * covariances]))


class PriorDesign:
    """The proposal of an iteration 0 drawn from the space's prior (a population's effects from
    N(0, tau^2) given each row's spread): its density is the prior's."""

    n_components = 0

    def __repr__(self):
        return "PRIOR_DESIGN"


#: the one :class:`PriorDesign`
PRIOR_DESIGN = PriorDesign()


def proposal_free_part(space, theta):
    """What a proposal's density at physical ``theta[N, p]`` needs that no proposal changes:
    ``(z, log |dz/du|, inside)``, the normalised coordinates, the log Jacobian from unit to
    normalised coordinates per row, and the rows strictly inside the bounds. Computed once for a
    block of samples that many proposals are evaluated at (:func:`log_proposal_density`)."""
    u = space.free_unit(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.log(u) - np.log1p(-u)
        log_jacobian = space.log_jacobian_unit_to_normalized(u)
    return z, log_jacobian, space.inside(theta)


def log_proposal_density(space, mixture, theta, free_part=None) -> np.ndarray:
    """Log density in unit coordinates of ``theta[N, p]`` under a proposal.

    ``mixture=None`` denotes the initial uniform design (density 1 on the unit cube),
    :data:`PRIOR_DESIGN` an initial design drawn from the prior (its density). ``free_part``:
    :func:`proposal_free_part` of ``theta``, when already at hand.
    """
    theta = np.asarray(theta, dtype=float)
    if mixture is PRIOR_DESIGN:
        return space.log_prior_draw(theta)
    if mixture is None:
        return np.zeros(theta.shape[0])
    z, log_jacobian, inside = proposal_free_part(space, theta) if free_part is None else free_part
    with np.errstate(divide="ignore", invalid="ignore"):
        out = mixture.log_pdf(z) + log_jacobian
    return np.where(inside, out, -np.inf)


# the most solved values one batched call of log_mixture_pdfs holds (64 MB): a fresh analysis
# of a long run evaluates hundreds of proposals at tens of thousands of samples
_BATCH_VALUES = 8_000_000


def log_mixture_pdfs(mixtures, z) -> np.ndarray:
    """``[m.log_pdf(z) for m in mixtures]`` as one array ``(len(mixtures), M)``, to the same
    bits: the components of many mixtures are solved in one batched call instead of one call
    each (a long run evaluates hundreds of proposals at each new block of samples)."""
    z = np.atleast_2d(np.asarray(z, dtype=float))
    for m in mixtures:
        if m.means.shape[1] != z.shape[1]:
            raise ValueError(f"points have {z.shape[1]} coordinates, a mixture {m.means.shape[1]}")
    out = np.empty((len(mixtures), z.shape[0]))
    per_component = max(z.size, 1)
    first = 0
    while first < len(mixtures):
        last, held = first, 0
        while last < len(mixtures) and (last == first or held + mixtures[last].n_components * per_component
                                        <= _BATCH_VALUES):
            held += mixtures[last].n_components * per_component
            last += 1
        out[first:last] = _batched_log_pdfs(mixtures[first:last], z)
        first = last
    return out


def _batched_log_pdfs(mixtures, z) -> np.ndarray:
    """:func:`log_mixture_pdfs` of a batch small enough to solve at once."""
    chol = np.concatenate([m._chol for m in mixtures])
    means = np.concatenate([m.means for m in mixtures])
    r = np.linalg.solve(chol, (z[None, :, :] - means[:, None, :]).transpose(0, 2, 1))
    comp = (np.array([w for m in mixtures for w in m._log_weights])[:, None] - 0.5 * np.sum(r * r, axis=1)
            - np.array([c for m in mixtures for c in m._log_norms])[:, None])
    sizes = np.array([m.n_components for m in mixtures])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    out = np.empty((len(mixtures), z.shape[0]))
    for size in np.unique(sizes):  # mixtures of one size: their components' logsumexp at once
        which = np.flatnonzero(sizes == size)
        rows = comp[(starts[which][:, None] + np.arange(size)).ravel()].reshape(which.size, size, -1)
        out[which] = logsumexp(rows, axis=1)
    return out


def log_proposal_densities(space, proposals, theta, free_part=None) -> np.ndarray:
    """:func:`log_proposal_density` of each of ``proposals`` at ``theta[N, p]``, as one array
    ``(len(proposals), N)`` to the same bits, the Gaussian mixtures among them evaluated
    together (:func:`log_mixture_pdfs`)."""
    theta = np.asarray(theta, dtype=float)
    out = np.empty((len(proposals), theta.shape[0]))
    mixtures = []
    for j, q in enumerate(proposals):
        if isinstance(q, Mixture):
            mixtures.append(j)
        else:  # the initial designs
            out[j] = log_proposal_density(space, q, theta)
    if mixtures:
        z, log_jacobian, inside = proposal_free_part(space, theta) if free_part is None else free_part
        with np.errstate(divide="ignore", invalid="ignore"):
            values = log_mixture_pdfs([proposals[j] for j in mixtures], z) + log_jacobian
        out[mixtures] = np.where(inside, values, -np.inf)
    return out


def draw_samples(space, mixture, n, rng) -> np.ndarray:
    """Exactly ``n`` draws from the mixture, mapped to physical units, strictly inside the bounds.

    Rows outside (possible only through floating-point saturation of the logistic map) are
    rejected and replaced by further draws; the draw order is i.i.d., no shuffling needed.
    """
    kept, count, rounds = [], 0, 0
    while count < n:
        rounds += 1
        if rounds > 1000:
            raise InputError(f"could not draw {n} samples inside the bounds (mixture saturates)")
        theta = space.from_normalized(mixture.sample(n - count, rng))
        theta = theta[space.inside(theta)]
        kept.append(theta)
        count += len(theta)
    return np.concatenate(kept)[:n]
