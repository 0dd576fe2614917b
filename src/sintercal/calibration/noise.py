"""Measurement-noise models of one observed series, and their log-likelihoods.

A series of n points ``y(t_i)`` is compared with a simulation ``x(t_i)`` through the residuals
``r_i = x_i - y_i`` in the series' own physical unit (a/R: dimensionless; temperature: K).

Noise level
    ``fixed``: known standard deviation sigma,

        log L = -S / (2 sigma^2) - n log sigma - (n/2) log 2 pi,

    ``estimated`` (default): sigma^2 unknown with an inverse-gamma prior InvGamma(a, b),
    ``b = a * scale^2`` (so ``E[1 / sigma^2] = 1 / scale^2``), marginalised analytically
    (a Student-t likelihood in the residual sum of squares S):

        log L = a log b - lnG(a) + lnG(a + n/2) - (n/2) log 2 pi - (a + n/2) log(b + S/2).

Correlation of neighbouring residuals
    ``none``: independent residuals, ``S = sum r_i^2``.
    ``ar1``: an Ornstein-Uhlenbeck (continuous-time AR(1)) correlation ``exp(-|dt| / tau)``.
    With ``phi_i = exp(-(t_i - t_{i-1}) / tau)`` the innovations ``e_1 = r_1``,
    ``e_i = (r_i - phi_i r_{i-1}) / sqrt(1 - phi_i^2)`` are independent with the same variance, so
    ``S = sum e_i^2`` and the log-determinant adds ``-1/2 sum log(1 - phi_i^2)``. Digitised curves
    resampled onto a fine grid have strongly correlated neighbours; treating them as independent
    counts every point of the original digitisation several times.
    ``correlation_breaks_s``: times b where the curve is discontinuous (a reconstructed curve that
    jumps at the end of a laser pulse). The correlation does not carry from a point at or before b
    to the next one after it (``phi_i = 0`` there): the segments are independent AR(1) series. A
    jump across a gap much shorter than tau is otherwise one innovation ``~ jump / sqrt(2 dt / tau)``
    that outweighs every other residual of the series.
    ``matern32``: the Matern-3/2 correlation ``(1 + sqrt(3) |dt| / l) exp(-sqrt(3) |dt| / l)``
    with ``l = correlation_time_s``, for a misfit that is *smooth* (a model's shape against a
    smooth curve). An AR(1) path is rough at every scale: it reads a smooth residual of amplitude
    A as a process of marginal sigma ~ A sqrt((1 - phi) / (1 + phi)), far below A, so the band of
    a new measurement it gives is too narrow; a Matern-3/2 path is once differentiable and
    carries A. The residuals are whitened by the Cholesky factor L of the correlation matrix
    (block-diagonal across breaks): ``e = L^-1 r``, ``S = sum e_i^2``, and the log-determinant
    adds ``-sum log L_ii``; each e_i is the residual given the earlier ones, so the terms chain
    as the AR(1) innovations do.

Shared noise level
    ``group``: series with the same group name share one unknown sigma (one instrument, one
    digitisation: the five PS neck curves come from one figure). Their sums of squares, point
    counts and log-determinants add before the one marginalisation, so a group of series is
    weighed by its total misfit, not series by series; ``fixed`` sigma needs no group.
    ``one_curve``: the group's members are one curve, not independent measurements (copies or
    rescalings of one reconstruction: the five PS temperature files are one curve scaled by the
    laser energy). The likelihood conditions on it once, through the group's first member; the
    others are predicted with the group's sigma but add nothing to the sums.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import gammaln, logsumexp

from sintercal.errors import ConfigError

KINDS = ("fixed", "estimated")
#: Accepted noise level (sigma or scale) in the series' unit: a/R is of order 0.1-1 and temperatures
#: rise by 10-300 K, so 1e-9 is far below any measurement and 1e4 far above any signal, while
#: sigma^2 and S / sigma^2 stay finite in float64 (1e-300 underflowed to "no finite log-weight").
NOISE_LEVEL_RANGE = (1e-9, 1e4)
CORRELATIONS = ("none", "ar1", "matern32")
#: the correlations with a time scale (``correlation_time_s``) and breaks
TIMED_CORRELATIONS = ("ar1", "matern32")


@dataclass(frozen=True)
class NoiseModel:
    """Noise of one series, in the series' physical unit.

    Attributes
    ----------
    kind : {"fixed", "estimated"}
        Known sigma, or sigma^2 marginalised under InvGamma(shape, shape * scale^2).
    sigma : float or None
        Standard deviation for ``kind="fixed"`` [unit of the series].
    scale : float or None
        Prior noise scale for ``kind="estimated"`` [unit of the series]: ``E[1/sigma^2] =
        1/scale^2``.
    shape : float
        Inverse-gamma shape ``a`` (> 0; small is weak: 1 means about one pseudo-observation).
    correlation : {"none", "ar1", "matern32"}
    correlation_time_s : float or None
        ``tau`` of the AR(1) correlation, or the length ``l`` of the Matern-3/2 one [s] (required
        for either); a list: a grid the likelihood averages over (0: independent residuals).
    correlation_breaks_s : tuple of float
        Times [s] across which the correlation does not carry (``"ar1"`` and ``"matern32"``).
    group : str or None
        Name of the set of series that share this sigma (``kind="estimated"`` only; all members
        need the same kind, scale, shape and ``one_curve``); None: the series has its own.
    one_curve : bool
        The group's members are one curve (copies or rescalings): only its first member enters
        the sums (requires ``group``).
    """

    kind: str = "estimated"
    sigma: float | None = None
    scale: float | None = None
    shape: float = 1.0
    correlation: str = "none"
    correlation_time_s: float | None = None
    correlation_breaks_s: tuple = ()
    group: str | None = None
    one_curve: bool = False

    def __post_init__(self):
        def positive(key):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                raise ConfigError("must be a positive number", key=f"noise.{key}", value=v)

        if self.kind not in KINDS:
            raise ConfigError(f"must be one of {KINDS}", key="noise.kind", value=self.kind)
        if self.correlation not in CORRELATIONS:
            raise ConfigError(f"must be one of {CORRELATIONS}", key="noise.correlation",
                              value=self.correlation)
        level = "sigma" if self.kind == "fixed" else "scale"
        positive(level)
        lo, hi = NOISE_LEVEL_RANGE
        if not lo <= getattr(self, level) <= hi:
            raise ConfigError(f"must lie in [{lo:g}, {hi:g}] in the series' unit (a/R: dimensionless, "
                              "temperature: K): beyond it sigma^2 under- or overflows the likelihood",
                              key=f"noise.{level}", value=getattr(self, level))
        positive("shape")
        grid = self.correlation_time_s
        if isinstance(grid, (list, tuple)):
            if self.correlation not in TIMED_CORRELATIONS:
                raise ConfigError(f"a grid of correlation times needs a correlation with a time scale "
                                  f"({', '.join(TIMED_CORRELATIONS)})", key="noise.correlation_time_s",
                                  value=list(grid))
            ok = all(not isinstance(v, bool) and isinstance(v, (int, float)) and np.isfinite(v) and v >= 0
                     for v in grid)
            if not ok or len(grid) < 2 or len(set(grid)) != len(grid):
                raise ConfigError("a grid of correlation times needs at least two distinct times "
                                  ">= 0 [s] (0: independent residuals)", key="noise.correlation_time_s",
                                  value=list(grid))
            object.__setattr__(self, "correlation_time_s", tuple(sorted(float(v) for v in grid)))
        elif self.correlation in TIMED_CORRELATIONS:
            positive("correlation_time_s")
        breaks = self.correlation_breaks_s
        if breaks is None or isinstance(breaks, (str, bytes)) or not hasattr(breaks, "__iter__"):
            raise ConfigError("must be a list of times [s]", key="noise.correlation_breaks_s", value=breaks)
        breaks = tuple(breaks)
        if breaks and self.correlation not in TIMED_CORRELATIONS:
            raise ConfigError("breaks cut a correlation: set correlation ar1 or matern32, or drop them",
                              key="noise.correlation_breaks_s", value=list(breaks))
        for b in breaks:
            if isinstance(b, bool) or not isinstance(b, (int, float)) or not np.isfinite(b):
                raise ConfigError("must be finite times [s]", key="noise.correlation_breaks_s", value=list(breaks))
        object.__setattr__(self, "correlation_breaks_s", tuple(float(b) for b in breaks))
        if self.group is not None:
            if not isinstance(self.group, str) or not self.group.strip():
                raise ConfigError("must be a non-empty name", key="noise.group", value=self.group)
            if self.kind != "estimated":
                raise ConfigError("a fixed sigma is known: only an estimated one is shared",
                                  key="noise.group", value=self.group)
        if not isinstance(self.one_curve, bool):
            raise ConfigError("must be true or false", key="noise.one_curve", value=self.one_curve)
        if self.one_curve and self.group is None:
            raise ConfigError("one_curve says the members of a group are one curve: name the group",
                              key="noise.one_curve", value=self.one_curve)

    @property
    def prior(self) -> tuple:
        """What members of one group must share: kind, scale, shape and one_curve."""
        return self.kind, self.scale, self.shape, self.one_curve

    def sharing_conflict(self, first: "NoiseModel") -> tuple | None:
        """Why this series cannot share one sigma with ``first``, its noise group's first member:
        ``(setting, what)``, the setting to change (``one_curve``, ``group`` for the rest of the
        prior, or ``correlation_time_s`` for the grid of correlation times) and what differs;
        None where they can share it."""
        if self.prior != first.prior:
            setting = "one_curve" if self.prior[:-1] == first.prior[:-1] else "group"
            return setting, f"kind, scale, shape and one_curve {self.prior} against {first.prior}"
        if self.correlation_grid != first.correlation_grid:
            return "correlation_time_s", (f"correlation-time grids {self.correlation_grid} against "
                                          f"{first.correlation_grid}")
        return None

    @property
    def correlation_grid(self) -> tuple:
        """The correlation times [s] the likelihood averages over (uniform prior): the grid of
        ``correlation_time_s``, or () for a single time or no correlation."""
        return self.correlation_time_s if isinstance(self.correlation_time_s, tuple) else ()

    def to_dict(self) -> dict:
        d = asdict(self)
        d["correlation_breaks_s"] = list(self.correlation_breaks_s)
        if self.correlation_grid:
            d["correlation_time_s"] = list(self.correlation_grid)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "NoiseModel":
        d = dict(d)
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise ConfigError(f"unknown noise setting; known: {sorted(cls.__dataclass_fields__)}",
                              key=f"noise.{unknown[0]}", value=d[unknown[0]])
        return cls(**d)

    def log_likelihood(self, residuals, times) -> np.ndarray:
        """Log-likelihood of residuals ``r[N, n]`` observed at ``times[n]`` [s]; ``[N]``.

        Rows with a non-finite residual get ``-inf``.
        """
        r = np.atleast_2d(np.asarray(residuals, dtype=float))
        s, log_det = self.sum_of_squares(r, times)
        return self.log_likelihood_of_sums(s, r.shape[1], log_det)

    def close_steps(self, times, fraction: float = 1e-3) -> np.ndarray:
        """Indices i of steps ``t_i -> t_{i+1}`` shorter than ``fraction`` of the (longest)
        correlation time or length that no break cuts: a jump there would be one innovation
        outweighing the rest of the series (AR(1) and Matern-3/2 alike)."""
        if self.correlation not in TIMED_CORRELATIONS:
            return np.zeros(0, dtype=int)
        t = np.asarray(times, dtype=float)
        tau = max(self.correlation_grid or (self.correlation_time_s,))
        phi, _ = ar1_steps(t, tau, self.correlation_breaks_s)
        return np.flatnonzero((np.diff(t) < fraction * tau) & (phi > 0))

    def sum_of_squares(self, residuals, times) -> tuple:
        """``(S[N], log_det)`` of residuals ``r[N, n]`` under this model's correlation; with a grid
        of correlation times ``(S[N, G], log_det[G])``, one column per time."""
        if not self.correlation_grid:
            return innovation_sum_of_squares(residuals, times, self.correlation,
                                             self.correlation_time_s, self.correlation_breaks_s)
        pairs = [innovation_sum_of_squares(residuals, times, self.correlation, tau, self.correlation_breaks_s)
                 for tau in self.correlation_grid]
        return np.stack([s for s, _ in pairs], axis=-1), np.array([d for _, d in pairs])

    def innovations(self, residuals, times) -> np.ndarray:
        """Independent innovations of residuals ``r[n]`` at ``times[n]`` [s] under this model's
        correlation (:func:`innovations`); with a grid, at the correlation time the residuals
        make most likely."""
        tau = self.correlation_time_s
        if self.correlation_grid:
            s, log_det = self.sum_of_squares(np.atleast_2d(residuals), times)
            ll = self._log_likelihood_each(s, np.asarray(residuals).shape[-1], log_det)
            tau = self.correlation_grid[int(np.argmax(ll[0]))]
        return innovations(residuals, times, self.correlation, tau, self.correlation_breaks_s)

    def correlated(self, e, times, pick=None) -> np.ndarray:
        """Unit-variance residuals ``[N, n]`` with this model's correlation from independent unit
        draws ``e[N, n]`` at ``times[n]`` [s] (:func:`correlate`); with a grid each row at its
        correlation time ``pick[N]`` (indices into :attr:`correlation_grid`)."""
        e = np.atleast_2d(np.asarray(e, dtype=float))
        if not self.correlation_grid:
            return correlate(e, times, self.correlation, self.correlation_time_s,
                             self.correlation_breaks_s)
        pick = np.asarray(pick)
        out = np.empty_like(e)
        for g, tau in enumerate(self.correlation_grid):
            rows = pick == g
            if rows.any():
                out[rows] = correlate(e[rows], times, self.correlation, tau, self.correlation_breaks_s)
        return out

    def log_likelihood_of_sums(self, s, n: int, log_det) -> np.ndarray:
        """Log-likelihood ``[N]`` from the (decorrelated) sums of squares ``s[N]`` of ``n`` points
        with the correlation term ``log_det``: one series, or a group's sums added. With a grid of
        correlation times (``s[N, G]``, ``log_det[G]``) the average over the grid (a uniform
        prior on its times), in log space."""
        ll = self._log_likelihood_each(s, n, log_det)
        if np.ndim(ll) == 2:
            with np.errstate(divide="ignore", invalid="ignore"):
                ll = logsumexp(ll, axis=1) - np.log(ll.shape[1])
            ll = np.where(np.isfinite(ll), ll, -np.inf)
        return ll

    def _log_likelihood_each(self, s, n: int, log_det) -> np.ndarray:
        """The log-likelihood of each row (and grid column) of the sums, elementwise."""
        s = np.asarray(s, dtype=float)
        if self.kind == "fixed":
            ll = -0.5 * s / self.sigma ** 2 - n * np.log(self.sigma) - 0.5 * n * np.log(2 * np.pi)
        else:
            a = float(self.shape)
            b = a * float(self.scale) ** 2
            ll = (a * np.log(b) - gammaln(a) + gammaln(a + 0.5 * n) - 0.5 * n * np.log(2 * np.pi)
                  - (a + 0.5 * n) * np.log(b + 0.5 * s))
        ll = ll + log_det
        return np.where(np.isfinite(ll), ll, -np.inf)

    def draw_correlation_given(self, s, n: int, rng, log_det) -> np.ndarray:
        """One draw per row of the index into :attr:`correlation_grid` from the correlation
        time's posterior given the grid's sums of squares ``s[N, G]`` of ``n`` points and
        ``log_det[G]`` (uniform prior over the grid)."""
        if log_det is None:  # the grid's times differ in their log-determinants
            raise ValueError("a grid of correlation times needs its log_det per time")
        s = np.asarray(s, dtype=float)
        ll = self._log_likelihood_each(s, n, log_det)
        p = np.exp(ll - np.max(ll, axis=1, keepdims=True))
        cum = np.cumsum(p / p.sum(axis=1, keepdims=True), axis=1)
        return np.minimum((rng.random((len(s), 1)) > cum).sum(axis=1), s.shape[1] - 1)

    def draw_sigma_given(self, s, n: int, rng, log_det=None, pick=None) -> np.ndarray:
        """One draw of sigma [unit] per row from its posterior given sums of squares ``s[N]`` of
        ``n`` points: sigma^2 ~ InvGamma(shape + n/2, shape scale^2 + s/2); the fixed sigma if
        fixed. With a grid (``s[N, G]``, ``log_det[G]``) each row takes the correlation time
        ``pick[N]`` (indices into the grid), by default drawn first from its posterior
        (:meth:`draw_correlation_given`)."""
        s = np.asarray(s, dtype=float)
        if s.ndim == 2:
            if pick is None:
                pick = self.draw_correlation_given(s, n, rng, log_det)
            s = s[np.arange(len(s)), pick]
        if self.kind == "fixed":
            return np.full(s.shape, float(self.sigma))
        a = float(self.shape)
        b = a * float(self.scale) ** 2
        return np.sqrt((b + 0.5 * s) / rng.gamma(a + 0.5 * n, 1.0, size=s.shape))

    def draw_sigma(self, n: int, rng) -> np.ndarray:
        """``n`` draws of sigma [unit] from the model before any data: the fixed sigma, or
        sigma^2 ~ InvGamma(shape, shape scale^2) (a measurement from it is Student-t with
        2 shape degrees of freedom and scale ``scale``)."""
        if self.kind == "fixed":
            return np.full(n, float(self.sigma))
        a = float(self.shape)
        return np.sqrt(a * float(self.scale) ** 2 / rng.gamma(a, 1.0, size=n))


def ar1_steps(times, tau, breaks=()):
    """``(phi_i, 1 - phi_i^2)`` between neighbouring times; 0 and 1 across a break."""
    t = np.asarray(times, dtype=float)
    dt = np.diff(t)
    if float(tau) == 0.0:  # a grid's independent member
        return np.zeros_like(dt), np.ones_like(dt)
    phi = np.exp(-dt / float(tau))
    one_minus = -np.expm1(-2.0 * dt / float(tau))  # 1 - phi^2 without cancellation
    for b in breaks:
        cut = (t[:-1] <= b) & (t[1:] > b)
        phi[cut] = 0.0
        one_minus[cut] = 1.0
    return phi, one_minus


def innovation_sum_of_squares(residuals, times, correlation="none", tau=None, breaks=()):
    """``(S[N], log_det)``: the sum of squared (decorrelated) residuals and the correlation's
    log-determinant term, ``-1/2 log det R`` of the correlation matrix R: ``-1/2 sum log(1 -
    phi_i^2)`` for AR(1), ``-sum log L_ii`` for Matern-3/2, 0 without correlation or at ``tau``
    0; ``breaks`` [s] cut the correlation (see the module docstring)."""
    r = np.atleast_2d(np.asarray(residuals, dtype=float))
    if correlation == "none" or float(tau) == 0.0:
        return np.sum(r * r, axis=1), 0.0
    if correlation == "matern32":
        factor = matern32_factor(times, tau, breaks)
        e = whiten(r, factor)
        return np.sum(e * e, axis=1), -float(np.sum(np.log(np.diag(factor))))
    phi, one_minus = ar1_steps(times, tau, breaks)
    e = decorrelate(r, phi, one_minus)
    return np.sum(e * e, axis=1), -0.5 * float(np.sum(np.log(one_minus)))


def matern32_factor(times, length, breaks=()) -> np.ndarray:
    """Lower Cholesky factor ``L[n, n]`` of the Matern-3/2 correlation matrix of ``times[n]`` [s]
    with length ``length`` [s], zero between points a break separates (block-diagonal).

    Raises
    ------
    ValueError
        Where the matrix is singular to working precision (repeated times, or points much closer
        than the length on a long, dense grid), naming the length to shorten.
    """
    t = np.asarray(times, dtype=float)
    cuts = tuple(sorted(float(b) for b in breaks))
    return _matern32_factor(t.tobytes(), t.size, float(length), cuts)


@lru_cache(maxsize=64)
def _matern32_factor(times_bytes: bytes, n: int, length: float, breaks: tuple) -> np.ndarray:
    # the likelihood asks for the same series' factor at every iteration: cached by value
    t = np.frombuffer(times_bytes, dtype=float, count=n)
    d = np.sqrt(3.0) * np.abs(t[:, None] - t[None, :]) / length
    k = (1.0 + d) * np.exp(-d)
    segment = np.searchsorted(np.asarray(breaks, dtype=float), t, side="left")  # breaks before t
    k[segment[:, None] != segment[None, :]] = 0.0
    try:
        factor = np.linalg.cholesky(k)
    except np.linalg.LinAlgError:
        factor = None
    if factor is None or not np.all(np.diag(factor) > 1e-7):
        raise ValueError(f"the Matern-3/2 correlation of {n} points over {t[0]:g}-{t[-1]:g} s at "
                         f"correlation_time_s {length:g} is singular to working precision (repeated "
                         f"or very close times): use a shorter correlation time or fewer points")
    factor.setflags(write=False)
    return factor


def whiten(r, factor) -> np.ndarray:
    """``e[N, n]`` with ``L e = r`` for residuals ``r[N, n]`` and a lower factor ``L`` (forward
    substitution: e_i is r_i less what the earlier points predict, over its conditional sd)."""
    return solve_triangular(factor, np.atleast_2d(r).T, lower=True, check_finite=False).T


def decorrelate(r, phi, one_minus):
    """Innovations ``e[N, n]`` of AR(1) residuals ``r[N, n]`` (unit variance ratio to sigma)."""
    e = np.empty_like(r)
    e[:, 0] = r[:, 0]
    e[:, 1:] = (r[:, 1:] - phi * r[:, :-1]) / np.sqrt(one_minus)
    return e


def innovations(residuals, times, correlation="none", tau=None, breaks=()) -> np.ndarray:
    """The independent innovations of residuals ``r[n]`` (or ``[N, n]``) under the correlation
    model: the residuals themselves without correlation, the AR(1)-decorrelated or
    Matern-whitened ones with it."""
    r = np.asarray(residuals, dtype=float)
    if correlation == "none" or float(tau) == 0.0:
        return r.copy()
    if correlation == "matern32":
        return whiten(r, matern32_factor(times, tau, breaks)).reshape(r.shape)
    phi, one_minus = ar1_steps(times, tau, breaks)
    return decorrelate(np.atleast_2d(r), phi, one_minus).reshape(r.shape)


def correlate(e, times, correlation="none", tau=None, breaks=()) -> np.ndarray:
    """Residuals ``r[N, n]`` of unit marginal variance with the model's correlation, made from
    independent unit innovations ``e[N, n]`` at ``times[n]`` [s]: the inverse of
    :func:`innovations` (AR(1): ``r_1 = e_1``, ``r_i = phi_i r_{i-1} + sqrt(1 - phi_i^2) e_i``;
    Matern-3/2: ``r = L e``). ``e`` itself without correlation."""
    e = np.atleast_2d(np.asarray(e, dtype=float))
    if correlation == "none" or float(tau) == 0.0:
        return e.copy()
    if correlation == "matern32":
        return e @ matern32_factor(times, tau, breaks).T
    phi, one_minus = ar1_steps(times, tau, breaks)
    scale = np.sqrt(one_minus)
    r = np.empty_like(e)
    r[:, 0] = e[:, 0]
    for i in range(1, e.shape[1]):
        r[:, i] = phi[i - 1] * r[:, i - 1] + scale[i - 1] * e[:, i]
    return r


def effective_points(times, correlation="none", tau=None, breaks=()) -> float:
    """Number of effectively independent points of a series: ``1 + sum (1 - phi_i) / (1 + phi_i)``
    for AR(1) (the variance-of-the-mean count), ``n`` without correlation."""
    t = np.asarray(times, dtype=float)
    if correlation == "none":
        return float(t.size)
    if correlation != "ar1":
        raise ValueError(f"effective_points counts AR(1) series, not {correlation!r}")
    phi, _ = ar1_steps(t, tau, breaks)
    return float(1.0 + np.sum((1.0 - phi) / (1.0 + phi)))
