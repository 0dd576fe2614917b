"""Pieces shared by the adaptive integrators (quasi-static pair, kinetic law): step-size control
for an order-3 error estimate and cubic Hermite dense output (numba, scalar, pure).

The two step loops themselves stay in their kernels: one driver for both would take the stage
function as an argument, and numba does not load a function with a function argument from its
on-disk cache (numba 0.68: no cache hit, every process recompiles it), which the warm-up relies on.
"""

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
