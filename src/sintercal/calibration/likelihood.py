"""Gaussian likelihood in log space with GrainLearning's covariance choices.

The covariance at time step t is ``Sigma_t = sigma * W~ * S_t`` with ``W~`` the diagonal inverse
observable weights normalised to determinant 1 and ``S_t = diag(max_t y_j^2)``
(``cov_scale="max"``, what the paper's runs used) or ``diag(y_{j,t}^2)`` (``"per_step"``).
Because ``sigma`` is a scalar multiplier, the data enter only through the sigma-free misfit

    chi2_i = sum_{experiments, t, j} (x_{ijt} - y_{jt})^2 / (W~_j S_{jt}),

and ``log L_i(sigma) = -chi2_i / (2 sigma) - n_data/2 log(2 pi sigma) - 1/2 sum log(W~ S)``.
The sigma search therefore costs O(N) per evaluation and never touches the curves again.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from sintercal.errors import ConfigError, InputError

COV_SCALES = ("max", "per_step")


class FailedSampleWarning(UserWarning):
    """Some simulations returned NaN/inf; those samples get weight 0."""


def normalized_inverse_weights(inverse_weights) -> np.ndarray:
    """Scale positive inverse weights ``w[d]`` so that ``prod(w) = 1`` (det W~ = 1)."""
    w = np.asarray(inverse_weights, dtype=float)
    return w / np.exp(np.mean(np.log(w)))


def unit_variances(values, inverse_weights=None, cov_scale="max", per_step_floor=1e-3):
    """Diagonal of ``W~ S_t`` (the covariance at sigma = 1) for every step.

    Parameters
    ----------
    values : array_like, shape (d, T)
        Observations.
    inverse_weights : array_like, shape (d,), optional
        Inverse observable weights (default ones), normalised to det 1 here.
    cov_scale : {"max", "per_step"}
        ``S_jt = max_t y_jt^2`` or ``y_jt^2``.
    per_step_floor : float
        For ``"per_step"``: ``|y_jt|`` is floored at ``per_step_floor * max_t |y_jt|`` so that an
        observation equal to 0 does not give a zero variance (GrainLearning divides by zero there).

    Returns
    -------
    numpy.ndarray, shape (T, d)
    """
    y = np.atleast_2d(np.asarray(values, dtype=float))
    d = y.shape[0]
    w = normalized_inverse_weights(np.ones(d) if inverse_weights is None else inverse_weights)
    ymax = np.max(np.abs(y), axis=1)
    if np.any(ymax == 0):
        raise InputError(f"observable(s) {np.flatnonzero(ymax == 0).tolist()} are identically 0: "
                         "the relative covariance is undefined")
    if cov_scale == "max":
        s = np.broadcast_to(ymax[:, None] ** 2, y.shape)
    elif cov_scale == "per_step":
        floor = per_step_floor * ymax[:, None]
        if np.any(np.abs(y) < floor):
            warnings.warn(f"cov_scale='per_step': {int(np.sum(np.abs(y) < floor))} observation(s) "
                          f"below {per_step_floor} x max were floored", stacklevel=2)
        s = np.maximum(np.abs(y), floor) ** 2
    else:
        raise ConfigError(f"cov_scale must be one of {COV_SCALES}", key="cov_scale",
                          value=cov_scale)
    return (w[:, None] * s).T.copy()


def covariance_matrices(values, sigma, inverse_weights=None, cov_scale="max", per_step_floor=1e-3):
    """Full covariance matrices ``Sigma_t = sigma W~ S_t``, shape (T, d, d) (diagonal)."""
    var = float(sigma) * unit_variances(values, inverse_weights, cov_scale, per_step_floor)
    cov = np.zeros(var.shape + (var.shape[1],))
    idx = np.arange(var.shape[1])
    cov[:, idx, idx] = var
    return cov


def log_likelihood_steps(sim, values, variances) -> np.ndarray:
    """Per-step Gaussian log-density ``log N(x_t; y_t, diag(var_t))``.

    Parameters
    ----------
    sim : array_like, shape (N, d, T)
        Simulations on the observation times.
    values : array_like, shape (d, T)
    variances : array_like, shape (T, d)
        Diagonal covariances per step (sigma included).

    Returns
    -------
    numpy.ndarray, shape (N, T)
    """
    sim = np.asarray(sim, dtype=float)
    var = np.asarray(variances, dtype=float).T  # (d, T)
    r2 = (sim - np.asarray(values, dtype=float)[None]) ** 2 / var[None]
    return -0.5 * (np.sum(r2, axis=1) + np.sum(np.log(2 * np.pi * var), axis=0)[None])


def interpolate_curves(sim_times, curves, times) -> np.ndarray:
    """Linear interpolation of simulated ``curves[N, d, T_sim]`` onto observation ``times[T]``.

    The simulation is interpolated, never the data; observation times outside the simulated
    range raise :class:`InputError` (no extrapolation).
    """
    st = np.asarray(sim_times, dtype=float)
    c = np.asarray(curves, dtype=float)
    t = np.asarray(times, dtype=float)
    if t[0] < st[0] or t[-1] > st[-1]:
        raise InputError(f"observation times [{float(t[0])!r}, {float(t[-1])!r}] exceed the "
                         f"simulated range [{float(st[0])!r}, {float(st[-1])!r}]; "
                         "extend the simulation")
    if st.size == 1:
        return np.repeat(c, t.size, axis=2)
    j = np.clip(np.searchsorted(st, t, side="right") - 1, 0, st.size - 2)
    frac = (t - st[j]) / (st[j + 1] - st[j])
    return c[..., j] * (1.0 - frac) + c[..., j + 1] * frac


@dataclass
class Misfit:
    """Sigma-free data misfit of a batch.

    Attributes
    ----------
    chi2 : numpy.ndarray, shape (N,)
        Sum over experiments, steps and observables of squared residuals over ``W~ S``; NaN for
        failed samples.
    n_data : int
        Number of data points (sum of d*T over experiments).
    log_det : float
        ``sum log(W~ S)`` over all data points (the sigma-free normalisation term).
    """

    chi2: np.ndarray
    n_data: int
    log_det: float

    @property
    def failed(self) -> np.ndarray:
        return ~np.isfinite(self.chi2)

    def log_likelihood(self, sigma) -> np.ndarray:
        """``log L_i(sigma)`` with the full Gaussian normalisation; -inf for failed samples."""
        ll = (-0.5 * self.chi2 / sigma - 0.5 * self.n_data * np.log(2 * np.pi * sigma)
              - 0.5 * self.log_det)
        return np.where(self.failed, -np.inf, ll)


def _validate_batch(exp, sim_times, curves, n):
    where = f"simulations[{exp.name!r}]"
    st = np.asarray(sim_times, dtype=float)
    c = np.asarray(curves, dtype=float)
    if st.ndim != 1 or st.size < 1 or not np.all(np.isfinite(st)) or np.any(np.diff(st) <= 0):
        raise InputError(f"{where}: simulated times must be finite and strictly increasing "
                         f"(shape {st.shape})")
    want = (n, exp.n_observables, st.size)
    if c.shape != want:
        raise InputError(f"{where}: curves must have shape (N, d, T_sim) = {want}, got {c.shape}")
    return st, c


def _interpolated(observations, simulations, n_samples):
    """``[(experiment, x[N, d, T])]`` on each experiment's times, and the failed-sample mask.

    Rows with any NaN/inf in any experiment are failed; all failed raises, some failed warns
    (:class:`FailedSampleWarning` names them).
    """
    if not isinstance(simulations, dict):
        raise InputError(f"simulations must be a dict name -> (times, curves), "
                         f"got {type(simulations).__name__}")
    missing = [e.name for e in observations if e.name not in simulations]
    if missing:
        raise InputError(f"simulations lack experiment(s) {missing}; got {sorted(simulations)}")
    failed = np.zeros(n_samples, dtype=bool)
    series = []
    for exp in observations:
        st, c = _validate_batch(exp, *simulations[exp.name], n_samples)
        failed |= ~np.all(np.isfinite(c), axis=(1, 2))
        series.append((exp, interpolate_curves(st, c, exp.times)))
    if failed.all():
        raise InputError(f"all {n_samples} simulations failed (NaN/inf); nothing to weight")
    if failed.any():
        warnings.warn(f"{int(failed.sum())} of {n_samples} simulations failed (NaN/inf) and get "
                      f"weight 0: samples {np.flatnonzero(failed).tolist()}", FailedSampleWarning,
                      stacklevel=3)
    return series, failed


def compute_misfit(observations, simulations, n_samples, cov_scale="max",
                   per_step_floor=1e-3) -> Misfit:
    """Misfit of a simulated batch against all experiments (the ``grainlearning`` likelihood).

    Parameters
    ----------
    observations : Observations
    simulations : dict
        ``{experiment_name: (sim_times[T_sim], curves[N, d, T_sim])}``.
    n_samples : int
        Expected batch size N.
    cov_scale, per_step_floor
        See :func:`unit_variances`.

    Returns
    -------
    Misfit
        Rows with any NaN/inf in any experiment are failed (chi2 = NaN).
    """
    series, failed = _interpolated(observations, simulations, n_samples)
    chi2 = np.zeros(n_samples)
    n_data, log_det = 0, 0.0
    for exp, x in series:
        if exp.weight == 0.0:
            continue  # a dropped series still has to be simulated sanely (checked above)
        # a series weight w divides its variances: chi2 scales by w, log det by -size log w
        var = unit_variances(exp.values, exp.inverse_weights, cov_scale, per_step_floor).T / exp.weight
        with np.errstate(invalid="ignore"):
            chi2 += np.sum((x - exp.values[None]) ** 2 / var[None], axis=(1, 2))
        n_data += var.size
        log_det += float(np.sum(np.log(var)))
    chi2[failed] = np.nan
    return Misfit(chi2, n_data, log_det)


def compute_log_likelihood(observations, simulations, n_samples) -> np.ndarray:
    """Untempered log-likelihood ``log L[N]`` of a batch under each series' noise model (the
    ``bayesian`` likelihood): residuals in the series' unit, series and experiments add.

    Every series must carry a :class:`~sintercal.calibration.noise.NoiseModel` and one observable;
    series of one noise ``group`` share their sigma (their sums of squares add before it is
    marginalised). Failed samples get ``-inf``.
    """
    series, failed = _interpolated(observations, simulations, n_samples)
    ll = np.zeros(n_samples)
    for noise, s, n, log_det in grouped_sums(series).values():
        with np.errstate(invalid="ignore"):
            ll += noise.log_likelihood_of_sums(s, n, log_det)
    ll[failed] = -np.inf
    return ll


def noise_key(exp) -> tuple:
    """What a series' sigma is learned with: ``("group", name)`` of its noise group, or
    ``("series", name)`` of the series alone."""
    return ("group", exp.noise.group) if exp.noise.group is not None else ("series", exp.name)


def is_copy(exp, counted) -> bool:
    """Whether a series repeats a curve already counted: a ``one_curve`` group's member after the
    first (``counted``: the noise keys seen so far)."""
    return exp.noise.one_curve and noise_key(exp) in counted


def counted_points(experiments) -> int:
    """Points the bayesian likelihood counts: every series' but a ``one_curve`` group's copies."""
    counted, n = set(), 0
    for exp in experiments:
        if not is_copy(exp, counted):
            n += exp.n_times
        counted.add(noise_key(exp))
    return n


def grouped_sums(series) -> dict:
    """``{noise_key: (noise, S[N], n, log_det)}`` of ``series = [(experiment, x[N, 1, T])]``: one
    entry per ungrouped series and one per noise group, its members' sums, point counts and
    log-determinants added (a ``one_curve`` group: its first member's alone).

    Raises
    ------
    InputError
        For a series without a noise model or with more than one observable, or group members
        whose noise priors differ (naming both series).
    """
    out, first = {}, {}
    for exp, x in series:
        if exp.noise is None:
            raise InputError(f"experiment {exp.name!r} has no noise model; the bayesian "
                             "likelihood needs one per series (fixed sigma or estimated)")
        if exp.n_observables != 1:
            raise InputError(f"experiment {exp.name!r}: the bayesian likelihood takes one "
                             f"observable per series, got {exp.n_observables}")
        with np.errstate(invalid="ignore"):
            s, log_det = exp.noise.sum_of_squares(x[:, 0, :] - exp.values[0][None], exp.times)
        key = noise_key(exp)
        if key not in out:
            out[key], first[key] = (exp.noise, s, exp.n_times, log_det), exp.name
            continue
        noise, s0, n0, d0 = out[key]
        conflict = exp.noise.sharing_conflict(noise)
        if conflict is not None:
            raise InputError(f"noise group {key[1]!r} shares one sigma: series {exp.name!r} and "
                             f"{first[key]!r} differ in {conflict[1]}")
        if is_copy(exp, out):
            continue  # the first member already counted this curve
        out[key] = (noise, s0 + s, n0 + exp.n_times, d0 + log_det)
    return out
