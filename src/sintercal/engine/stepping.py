"""The adaptive step loop shared by the integrators of the quasi-static pair and the kinetic law
(numba, scalar, pure): segments at the laser's switches, the first and the clipped step of a
segment, the scaled error of an order-3 estimate, step-size control after a rejection or an
acceptance, and cubic Hermite dense output.

Each kernel keeps only its stages (explicit Runge-Kutta for the kinetic law, a Rosenbrock
W-method for the overdamped pair) and the loop's control flow between these calls. One driver
that takes the stages as functions of the kernel's state gives the same bits but runs and
compiles markedly slower (docs/engine.md, "One step loop"), so the control flow stays in each
kernel.
"""

import math

import numpy as np
from numba import njit

#: the step never shrinks below this factor after a rejection, nor grows beyond GROWTH_MAX
SHRINK_MIN = 0.2
GROWTH_MAX = 5.0


@njit(cache=True, inline="always")
def shrunk_step(h, err):
    """The next try after a rejected step with scaled error ``err`` > 1 (third-order estimate)."""
    return h * max(SHRINK_MIN, 0.8 * err ** (-1.0 / 3.0))


@njit(cache=True, inline="always")
def grown_step(h, err, safety):
    """The next step after an accepted one with scaled error ``err`` <= 1."""
    return h * (min(GROWTH_MAX, safety * err ** (-1.0 / 3.0)) if err > 0.0 else GROWTH_MAX)


@njit(cache=True, inline="always")
def hermite_weights(sig):
    """Cubic Hermite basis at the fraction ``sig`` of a step: weights of y0, h f0, y1, h f1."""
    h00 = (1.0 + 2.0 * sig) * (1.0 - sig) * (1.0 - sig)
    h10 = sig * (1.0 - sig) * (1.0 - sig)
    h01 = sig * sig * (3.0 - 2.0 * sig)
    h11 = sig * sig * (sig - 1.0)
    return h00, h10, h01, h11


@njit(cache=True, inline="always")
def pulse_segments(t_start, t_end, pulse_start, pulse_duration, heated):
    """Segment bounds of an adaptive run from ``t_start`` to ``t_end`` [s]: the laser pulse's start
    and end are step boundaries, so no step straddles the switch of the forcing.

    Returns ``(bounds[4], n_bounds, has_laser)``: the segments are ``bounds[s] .. bounds[s + 1]``
    for ``s < n_bounds - 1`` (empty ones are skipped by the caller); with a laser the pulse is
    segment 1. ``has_laser``: ``heated`` and the pulse overlaps the run.
    """
    p_start = max(pulse_start, 0.0)
    p_stop = pulse_start + pulse_duration
    bounds = np.array([t_start, t_end, t_end, t_end])
    if heated and p_start < t_end and p_stop > t_start:
        bounds[1] = min(max(p_start, t_start), t_end)
        bounds[2] = min(max(p_stop, t_start), t_end)
        return bounds, 4, True
    return bounds, 2, False


@njit(cache=True, inline="always")
def segment(bounds, seg, has_laser):
    """Segment ``seg`` of :func:`pulse_segments`: ``(t_a, t_b, laser_on)`` [s]; empty when
    ``t_b <= t_a``. The laser is on in segment 1 only."""
    return bounds[seg], bounds[seg + 1], has_laser and seg == 1


@njit(cache=True, inline="always")
def segment_first_step(h, t_a, t_b, fraction):
    """The first try in segment ``[t_a, t_b]`` [s]: ``fraction`` of the segment at the run's start
    (``h`` = 0), otherwise the step the previous segment ended with, at most the whole segment."""
    return fraction * (t_b - t_a) if h == 0.0 else min(h, t_b - t_a)


@njit(cache=True, inline="always")
def clipped_step(t, h, t_b):
    """``h``, or the rest of the segment when a step of ``h`` from ``t`` would end within 1 % of a
    step before ``t_b`` or beyond it (no sliver step at a switch of the forcing)."""
    return t_b - t if t + 1.01 * h >= t_b else h


@njit(cache=True, inline="always")
def scaled_error(err, e_i, y_old, y_new, ref, scale, rtol):
    """The running maximum ``err`` with component error ``e_i`` scaled by ``rtol`` times its
    absolute floor ``scale`` plus its size (the larger of the old and new values above ``ref``)."""
    size = max(abs(y_old - ref), abs(y_new - ref))
    return max(err, e_i / (rtol * (scale + size)))


@njit(cache=True, inline="always")
def finite_error(err):
    """A non-finite error estimate counts as a large one: the step is rejected and shrunk."""
    return err if math.isfinite(err) else 1e10


@njit(cache=True, inline="always")
def hermite_point(y0, f0, y1, f1, h, sig, out):
    """Cubic Hermite dense output at the fraction ``sig`` of a step of length ``h`` from state
    ``y0`` (derivative ``f0``) to ``y1`` (derivative ``f1``), written into ``out``."""
    h00, h10, h01, h11 = hermite_weights(sig)
    for i in range(out.shape[0]):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
