"""Quasi-static (inertia-free) pair: force balance plus adaptive, stiff-capable ODE integration.

Where the pair's mechanical relaxation (its collision time t_c) is short against the time on which
the force balance moves, the dynamic pair sits at the balance f_n = f_s D at every instant. Then the
overlap is an algebraic function of the plastic overlap and the temperatures,

    k1(T) (1 + dk delta_p) (delta - delta_p) = f_s D      (unloading branch; the virgin loading
                                                          branch where the history maximum moves),

the sinter rate uses f_n = f_s D (so d(delta_p)/dt = g(delta) D for the mercurydpm laws and the
paper law's own rate), and only the state y = (delta_p, T1, T2) and the energy ledger
(absorbed, convected, radiated) are integrated: ~10^2-10^3 adaptive steps instead of ~10^5-10^7
velocity-Verlet steps. Same contact laws, same heat model, same outputs as the dynamic kernel.

Integrator: the L-stable Rosenbrock (W-)method of Shampine & Reichelt (1997; MATLAB's ode23s),
order 2 with an order-3 error estimate, finite-difference Jacobian, the formula's own continuous
extension as dense output at the requested times, the laser pulse's start and end as segment
boundaries (the forcing jumps there), the cap of the plastic overlap as an event. The ledger is a
set of quadratures that the method integrates with the same stages; since the energy balance is a
linear invariant of the ODE and the Jacobian respects it (column by column), absorbed = stored + convected + radiated holds to rounding, as in the dynamic kernel.

Validity (docs/model.md section 6; docs/engine.md "Fidelity"): the dynamic pair carries the inertial force
m x'' that this model drops (x: half the centre distance). It moves the pair by m |x''| / (2 k2hat)
and changes the force that drives the sintering by m |x''| relative to the pull f_s D, so delta_p
drifts by d(delta_p)/dt m |x''| / (f_s D) per unit time. Over the neck radius a (d(a/R) = d(delta)/2a)
the kernel reports

    Lambda = max_t m |x''| / (2 k2hat a)  +  integral of d(delta_p)/dt m |x''| / (f_s D) / (2a) dt,

with x'' the acceleration the quasi-static solution demands (sintering, thermal expansion and thermal
softening all move the balance; a finite difference over accepted steps), an estimate of |delta a/R|.
The model is valid where Lambda <= ``integration.quasistatic.max_lag``.
"""

import math

import numpy as np
from numba import njit, prange

from . import layout as L
from .stepping import (clipped_step, finite_error, grown_step, pulse_segments, scaled_error, segment,
                       segment_first_step, shrunk_step)
from .contact import elastic_force, mercurydpm_sinter_gain, paper_sinter_rate, plastic_limits, sinter_constants
from .heat import heat_constants, laser_powers, pair_heat_flows, thermal_state
from .integrator import write_row

N_STATE = 7          # s (overlap at reference radii), delta_p, T1, T2, absorbed, convected, radiated
N_STIFF = 4          # the states the right-hand side depends on (the ledger does not feed back)
ROS_D = 1.0 / (2.0 + math.sqrt(2.0))
ROS_E32 = 6.0 + math.sqrt(2.0)
JACOBIAN_REUSE = 8    # accepted steps per finite-difference Jacobian
# how the right-hand side treats the cap delta* of the plastic overlap: by the state (output rows,
# the start), free (the law's rate even past the cap, within a step) or held (at the cap: no rate)
CAP_BY_STATE, CAP_FREE, CAP_HELD = range(3)

# per-sample statistics stats[N, N_STATS]: the validity number Lambda [-], steps tried, steps rejected
STAT_LAG, STAT_STEPS, STAT_REJECTED, N_STATS = range(4)
# per-output-interval validity terms lag[N, K, N_LAG]: largest instantaneous lag, summed plastic drift
LAG_INSTANT, LAG_DRIFT, N_LAG = range(3)


# called, not inlined: copied into each of its eight call sites it doubled the kernel's compile
# time, for no gain in speed
@njit(cache=True, error_model="numpy")
def _state(y, p, law, sc, hc, laser_on, table, f, cap):
    """Right-hand side f = dy/dt of the overdamped pair at state y; returns the derived state.

    y = (s, delta_p, T1, T2, absorbed, convected, radiated), s = 2 R0 - 2 x the overlap at the
    reference radii (x: half the centre distance), so the overlap is delta = s + R1 + R2 - 2 R0.
    Inertia dropped: f_n = f_el - gamma_n v_n = f_s D, so the approach velocity is
    v_n = (f_el - f_s D) / gamma_n (ds/dt = -v_n) and the sinter rate sees f_n = f_s D.

    The cap delta* of the plastic overlap is a kink in the rate; ``cap`` (``CAP_*``) says which side
    of it the step integrates: the integrator keeps one side within a step and meets the cap as an
    event (a rate cut off at the cap inside the stages creeps up to it in ever shorter steps).

    Returns
    -------
    delta, delta_p, k2hat, regime, rbar, delta_star
        Overlap [m], plastic overlap after the history maximum (and the cap, under
        ``CAP_BY_STATE``) [m], unloading stiffness [N/m], regime code, mean radius [m], the cap [m]
        (inf out of contact).
    """
    r_ref = p[L.RADIUS]
    diameter = r_ref  # D = 2R* with the reference radius, as the dynamic kernel's sinter laws
    pull = p[L.SINTER_ADHESION] * diameter
    t1 = y[2]
    t2 = y[3]
    rad_1, rad_2, k1 = thermal_state(hc, t1, t2)
    delta = y[0] + rad_1 + rad_2 - 2.0 * r_ref
    for i in range(N_STATE):
        f[i] = 0.0
    dp = 0.0
    k2hat = k1
    regime = L.REGIME_NONE
    delta_star = math.inf
    if delta > 0.0:
        delta_star, dk = plastic_limits(k1, p[L.K2MAX], p[L.PHI_F], diameter)
        f_el, dp, k2hat, _ = elastic_force(delta, y[1], k1, p[L.KC], delta_star, dk)
        f[0] = (pull - f_el) / p[L.DAMPING]  # ds/dt = -v_n
        if cap == CAP_HELD or (cap == CAP_BY_STATE and dp >= delta_star):
            if cap == CAP_BY_STATE:
                dp = delta_star
            regime = L.REGIME_CAP
        elif law == L.LAW_PAPER:
            rate, regime, _ = paper_sinter_rate(delta, r_ref, sc.x_jkr, sc.x_visc, sc.paper_ve, sc.k_rate, 0.0)
            f[1] = rate
        else:
            gain, regime, _ = mercurydpm_sinter_gain(delta, sc, math.nan)
            f[1] = gain * diameter  # g f_n / f_s with f_n = f_s D
    if hc.on:
        qc1, qr1, qc2, qr2, q12, _ = pair_heat_flows(hc, t1, t2, rad_1, rad_2, delta, rad_1 + rad_2 - delta)
        e_in_1 = 0.0
        e_in_2 = 0.0
        if laser_on:
            e_in_1, e_in_2 = laser_powers(hc, delta, rad_1, rad_2, table)
        f[2] = (qc1 + qr1 + q12 + e_in_1) / hc.mcp
        f[3] = (qc2 + qr2 - q12 + e_in_2) / hc.mcp
        f[4] = e_in_1 + e_in_2
        f[5] = -(qc1 + qc2)
        f[6] = -(qr1 + qr2)
    return delta, dp, k2hat, regime, 0.5 * (rad_1 + rad_2), delta_star


@njit(cache=True, inline="always")
def _rosenbrock_point(y0, k1, k2, h, sig, out):
    """The formula's continuous extension (Shampine & Reichelt 1997, eq. 4.2; MATLAB's ntrp23s) at
    the fraction ``sig`` of a step of length ``h`` from ``y0`` with stages ``k1``, ``k2``: second
    order, and it damps the stiff modes as the step does (y0 + h k2 at ``sig`` = 1)."""
    c = 1.0 / (1.0 - 2.0 * ROS_D)
    w1 = sig * (1.0 - sig) * c
    w2 = sig * (sig - 2.0 * ROS_D) * c
    for i in range(out.shape[0]):
        out[i] = y0[i] + h * (w1 * k1[i] + w2 * k2[i])


@njit(cache=True, inline="always", error_model="numpy")
def _solve_w(w, rhs, jl, hd, a, b, out):
    """Solve (I - h d J) k = rhs: a 4x4 block (Gaussian elimination with partial pivoting) for the
    states that feed back, then the ledger rows k_l = rhs_l + h d J_l k_stiff. ``a``, ``b``: scratch."""
    n = N_STIFF
    for r in range(n):
        b[r] = rhs[r]
        for c in range(n):
            a[r, c] = w[r, c]
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[piv, c]):
                piv = r
        if piv != c:
            for k in range(n):
                a[c, k], a[piv, k] = a[piv, k], a[c, k]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, n):
            m = a[r, c] / a[c, c]
            for k in range(c, n):
                a[r, k] -= m * a[c, k]
            b[r] -= m * b[c]
    for c in range(n - 1, -1, -1):
        s = b[c]
        for k in range(c + 1, n):
            s -= a[c, k] * out[k]
        out[c] = s / a[c, c]
    for r in range(N_STIFF, N_STATE):
        s = rhs[r]
        for k in range(N_STIFF):
            s += hd * jl[r - N_STIFF, k] * out[k]
        out[r] = s


@njit(cache=True, error_model="numpy")
def _write_row(row, y, p, law, sc, hc, t_init, table, f, held):
    # held at the cap, a row is at the cap: by state alone, a cap that rises as the pair cools
    # would read the held delta_p, set at the step's start, as below it
    delta, dp, _, regime, rbar, delta_star = _state(y, p, law, sc, hc, False, table, f,
                                                    CAP_HELD if held else CAP_BY_STATE)
    if held:
        dp = min(dp, delta_star)  # a cap that fell with heating within the step, as by state
    return write_row(row, delta, rbar, y[2], y[3], dp, regime, y[4], hc.mcp * (y[2] + y[3] - 2.0 * t_init),
                     y[5], y[6])


@njit(cache=True, error_model="numpy")
def _run_one_qs(p, law, t_out, t_start, y_start, rtol, max_steps, table, rows, stats, lag):
    """Integrate one overdamped pair from ``t_start`` on; returns a ``STATUS_*`` code.

    Fills the rows with t_out > t_start (all rows when t_start = 0; columns ``ROW_*``) and
    ``stats`` (layout ``STAT_*``). ``y_start`` is the state at ``t_start`` (s, delta_p, T1, T2,
    absorbed, convected, radiated), or NaN in its first entry for the scene's own initial state at
    t = 0. ``lag[j]`` (layout ``LAG_*``) receives the validity terms of the steps ending in output
    interval (t_out[j-1], t_out[j]]: the largest instantaneous lag and the summed plastic drift
    (module docstring).
    """
    sc = sinter_constants(p)
    hc = heat_constants(p)
    r_ref = p[L.RADIUS]
    mass = p[L.MASS]
    t_init = p[L.T_INITIAL]
    # error scales: lengths against 1 % of R plus their size, temperatures against 1 K plus their rise
    scale = np.array([1e-2 * r_ref, 1e-2 * r_ref, 1.0, 1.0])
    ref = np.array([0.0, 0.0, t_init, t_init])  # temperatures: error relative to their rise

    y = np.zeros(N_STATE)
    if math.isnan(y_start[0]):
        rad_1, rad_2, _ = thermal_state(hc, t_init, t_init)
        y[0] = p[L.OVERLAP0] + 2.0 * r_ref - (rad_1 + rad_2)
        y[1] = p[L.PLASTIC0]
        y[2] = t_init
        y[3] = t_init
    else:
        for i in range(N_STATE):
            y[i] = y_start[i]
    f0 = np.empty(N_STATE)
    f1 = np.empty(N_STATE)
    f2 = np.empty(N_STATE)
    fj = np.empty(N_STATE)
    yt = np.empty(N_STATE)
    ynew = np.empty(N_STATE)
    k1v = np.empty(N_STATE)
    k2v = np.empty(N_STATE)
    k3v = np.empty(N_STATE)
    rhs = np.empty(N_STATE)
    jac = np.empty((N_STATE, N_STIFF))
    w = np.empty((N_STIFF, N_STIFF))
    wa = np.empty((N_STIFF, N_STIFF))
    wb = np.empty(N_STIFF)
    jl = np.empty((N_STATE - N_STIFF, N_STIFF))

    # segments: the laser pulse switches the forcing on and off
    t_end = t_out[t_out.shape[0] - 1]
    bounds, nb, has_laser = pulse_segments(t_start, t_end, p[L.PULSE_START], p[L.PULSE_DURATION],
                                           hc.on and hc.laser_power > 0.0)

    j = 0
    n_out = t_out.shape[0]
    while j < n_out and t_out[j] <= t_start and t_start > 0.0:
        j += 1  # rows up to the hand-over belong to the dynamic run
    while j < n_out and t_out[j] <= 0.0:
        if not _write_row(rows[j], y, p, law, sc, hc, t_init, table, fj, False):
            return L.STATUS_NONFINITE
        j += 1

    inst = 0.0  # largest instantaneous lag
    acc = 0.0   # accumulated plastic drift
    pull = p[L.SINTER_ADHESION] * r_ref
    steps = 0
    rejected = 0
    h = 0.0
    start = _state(y, p, law, sc, hc, False, table, f0, CAP_BY_STATE)
    at_cap = start[3] == L.REGIME_CAP
    if at_cap:  # a hand-over's delta_p above a cap that fell in the dynamic run's last step
        y[1] = min(y[1], start[5])
    for seg in range(nb - 1):
        t_a, t_b, laser_on = segment(bounds, seg, has_laser)
        if t_b <= t_a:
            continue
        jac_age = JACOBIAN_REUSE
        t = t_a
        cap = CAP_HELD if at_cap else CAP_FREE
        _state(y, p, law, sc, hc, laser_on, table, f0, cap)
        h = segment_first_step(h, t_a, t_b, 1e-6)
        h_min = 1e-15 * max(t_b, 1.0)
        while t < t_b:
            if steps >= max_steps:
                return L.STATUS_TOO_MANY_STEPS
            h = clipped_step(t, h, t_b)
            # finite-difference Jacobian of the states that feed back: fresh after a rejection or
            # a new segment, otherwise reused for JACOBIAN_REUSE steps (the order-2 solution of
            # this W-formula needs no exact Jacobian; the error estimate keeps the steps honest)
            fresh = jac_age >= JACOBIAN_REUSE
            if fresh:
                jac_age = 0
            jac_age += 1
            for c in range(N_STIFF if fresh else 0):
                eps = 1e-7 * (abs(y[c]) + scale[c])
                for i in range(N_STATE):
                    yt[i] = y[i]
                yt[c] += eps
                _state(yt, p, law, sc, hc, laser_on, table, fj, cap)
                for i in range(N_STATE):
                    jac[i, c] = (fj[i] - f0[i]) / eps
            hd = h * ROS_D
            for r in range(N_STIFF):
                for c in range(N_STIFF):
                    w[r, c] = (1.0 if r == c else 0.0) - hd * jac[r, c]
            for r in range(N_STATE - N_STIFF):
                for c in range(N_STIFF):
                    jl[r, c] = jac[N_STIFF + r, c]
            # Rosenbrock stages (Shampine & Reichelt 1997; autonomous within a segment)
            _solve_w(w, f0, jl, hd, wa, wb, k1v)
            for i in range(N_STATE):
                yt[i] = y[i] + 0.5 * h * k1v[i]
            _state(yt, p, law, sc, hc, laser_on, table, f1, cap)
            for i in range(N_STATE):
                rhs[i] = f1[i] - k1v[i]
            _solve_w(w, rhs, jl, hd, wa, wb, k2v)
            for i in range(N_STATE):
                k2v[i] += k1v[i]
                ynew[i] = y[i] + h * k2v[i]
            d_new, dp_new, k2_new, _, rbar_new, dstar_new = _state(ynew, p, law, sc, hc, laser_on, table, f2, cap)
            for i in range(N_STATE):
                rhs[i] = f2[i] - ROS_E32 * (k2v[i] - f1[i]) - 2.0 * (k1v[i] - f0[i])
            _solve_w(w, rhs, jl, hd, wa, wb, k3v)
            err = 0.0
            for i in range(N_STIFF):
                e_i = h / 6.0 * abs(k1v[i] - 2.0 * k2v[i] + k3v[i])
                err = scaled_error(err, e_i, y[i], ynew[i], ref[i], scale[i], rtol)
            err = finite_error(err)
            steps += 1
            if err > 1.0:
                rejected += 1
                jac_age = JACOBIAN_REUSE
                h = shrunk_step(h, err)
                if h < h_min:
                    return L.STATUS_STEP_UNDERFLOW
                continue
            # the cap as an event: a step that passes it by more than the tolerance is retried up
            # to the crossing (linear in delta_p); one that ends within the tolerance of it holds.
            # A retry that the sliver rule of clipped_step would stretch back to the segment's end
            # (to overshoot again, without end) is cut to 0.98 of the step. Accepted and clipped
            # instead: a crossing closer than h_min, and a cap that fell below the step's start
            cap_tol = rtol * (scale[1] + dstar_new)
            if cap == CAP_FREE and dp_new > dstar_new + cap_tol and dstar_new > y[1]:
                frac = (dstar_new - y[1]) / (dp_new - y[1])
                if t + 1.01 * frac * h >= t_b:
                    frac = min(frac, 0.98)
                if frac * h >= h_min:
                    rejected += 1
                    h *= frac
                    continue
            # accepted: dense output at the requested times in (t, t + h], the formula's own
            # interpolant of its stages (not the cubic Hermite of the end slopes, whose h f term
            # amplifies the stiff overlap's residual after a long step into a slow wiggle)
            t_new = t + h
            while j < n_out and t_out[j] <= t_new:
                sig = (t_out[j] - t) / h
                _rosenbrock_point(y, k1v, k2v, h, sig, yt)
                if not _write_row(rows[j], yt, p, law, sc, hc, t_init, table, fj, at_cap):
                    return L.STATUS_NONFINITE
                j += 1
            # validity: the neglected inertial force m |x''| shifts the position by m |x''| / (2 k2hat)
            # and the sinter force by m |x''| relative to the pull, so delta_p drifts by
            # d(delta_p)/dt m |x''| / (f_s D) per unit time; both over the neck radius (d(a/R) = d(delta)/2a)
            if d_new > 0.0:
                accel = 0.5 * abs(f2[0] - f0[0]) / h
                a_neck = math.sqrt(rbar_new * d_new)
                lam_step = mass * accel / (2.0 * k2_new * a_neck)
                drift = 0.5 * (abs(f0[1]) + abs(f2[1])) * mass * accel / pull * h / (2.0 * a_neck)
                jj = min(j, n_out - 1)
                lag[jj, LAG_INSTANT] = max(lag[jj, LAG_INSTANT], lam_step)
                lag[jj, LAG_DRIFT] += drift
                inst = max(inst, lam_step)
                acc += drift
            for i in range(N_STATE):
                y[i] = ynew[i]
                f0[i] = f2[i]
            y[1] = dp_new  # the history maximum, as the dynamic kernel applies it
            # held at the cap while delta_p reaches it (clipped where delta* falls, as the dynamic
            # kernel clips); freed where delta* rises above it (thermal stiffening)
            held = dp_new >= dstar_new - cap_tol
            if held:
                y[1] = dstar_new
            switched = held != at_cap
            if switched:
                at_cap = held
                cap = CAP_HELD if held else CAP_FREE
                jac_age = JACOBIAN_REUSE  # the rate's derivatives change across the kink
            if switched or (held and ynew[1] != dstar_new):  # delta_p set to the cap, which moves with T
                _state(y, p, law, sc, hc, laser_on, table, f0, cap)  # the slope at the state kept
            t = t_new
            if not (math.isfinite(y[0]) and math.isfinite(y[1]) and math.isfinite(y[2])):
                return L.STATUS_NONFINITE
            h = grown_step(h, err, 0.8)
    while j < n_out:  # rows at the very end (round-off in the last boundary)
        if not _write_row(rows[j], y, p, law, sc, hc, t_init, table, fj, at_cap):
            return L.STATUS_NONFINITE
        j += 1
    stats[STAT_LAG] = inst + acc
    stats[STAT_STEPS] = steps
    stats[STAT_REJECTED] = rejected
    return L.STATUS_OK


@njit(parallel=True, cache=True, error_model="numpy")
def run_batch_qs(P, law, t_out, t_start, y_start, rtol, max_steps, table, rows, status, stats, lag):
    """Overdamped integration of every row of ``P`` into the caller's arrays.

    Parameters
    ----------
    P, law, table :
        As the dynamic :func:`sintercal.engine.integrator.run_batch`.
    t_out : ndarray[K]
        Output times [s], increasing.
    t_start : ndarray[N]
        Start time of each sample [s] (0, or the hand-over time from the dynamic kernel).
    y_start : ndarray[N, N_STATE]
        State at ``t_start`` (NaN first entry: the scene's initial state).
    rtol : float
        Relative tolerance of the adaptive step (absolute floors: 1 % of R for lengths, 1 K).
    max_steps : int
        Adaptive steps allowed per sample.
    rows : ndarray[N, K, N_ROW]
        Filled with the output rows at t_out > t_start (all when t_start = 0).
    status : ndarray[N] of int64
        Filled with each sample's ``STATUS_*`` code.
    stats : ndarray[N, N_STATS]
        Filled with each sample's statistics (``STAT_*``).
    lag : ndarray[N, K, N_LAG], zeros
        Receives the per-output-interval validity terms (``LAG_*``).
    """
    for i in prange(P.shape[0]):
        status[i] = _run_one_qs(P[i], law, t_out, t_start[i], y_start[i], rtol, max_steps, table, rows[i],
                                stats[i], lag[i])
