"""Batched velocity-Verlet integration of the sintering pair (numba, parallel over samples).

One kernel runs N independent pairs (rows of the parameter matrix ``P``, columns named in
:mod:`.layout`) for ``n_steps`` steps of size ``dt`` and records the state after ``out_steps[k]``
completed steps. The step order is MercuryDPM's (docs/model.md section 2): an initial force evaluation at
rest; then per step: half kick, drift, forces (normal law, plastic-overlap update), after-force hook
(temperatures, radii, k1(T)), half kick.

The pair is symmetric (equal masses, equal and opposite forces), so only particle 2's position ``x``
(half the centre distance) and velocity ``v`` are integrated: MercuryDPM's separate updates of both
particles produce exactly negated values, so this is the same arithmetic.
"""

import math

from numba import njit, prange

from . import layout as L
from .contact import elastic_force, mercurydpm_sinter_gain, paper_sinter_rate, plastic_limits, sinter_constants
from .heat import exponential_euler_heat, heat_constants, laser_powers, pulse_overlap, thermal_state


@njit(cache=True, error_model="numpy")
def count_steps(t_end, dt):
    """Number of steps MercuryDPM takes: it loops while the accumulated time ``t += dt`` < t_end."""
    t = 0.0
    n = 0
    while t < t_end:
        t += dt
        n += 1
    return n


@njit(cache=True, inline="always", error_model="numpy")
def write_row(row, delta, rbar, t1, t2, delta_p, regime, absorbed, stored, convected, radiated):
    """Fill one output row (columns ``ROW_*``); False if the state is not finite."""
    row[L.ROW_NECK] = math.sqrt(delta / rbar) if delta > 0.0 else 0.0
    row[L.ROW_T1] = t1
    row[L.ROW_T2] = t2
    row[L.ROW_OVERLAP] = delta
    row[L.ROW_PLASTIC] = delta_p
    row[L.ROW_REGIME] = regime
    row[L.ROW_LEDGER + L.LEDGER_ABSORBED] = absorbed
    row[L.ROW_LEDGER + L.LEDGER_STORED] = stored
    row[L.ROW_LEDGER + L.LEDGER_CONVECTED] = convected
    row[L.ROW_LEDGER + L.LEDGER_RADIATED] = radiated
    return math.isfinite(delta) and math.isfinite(t1) and math.isfinite(t2)


@njit(cache=True, error_model="numpy")
def _run_one(p, law, dt, n_steps, out_steps, table, rows, final, start_step, start):
    """Integrate one pair up to ``n_steps`` completed steps; returns a ``STATUS_*`` code.

    Fills ``rows[j]`` (columns ``ROW_*``) at the completed-step counts
    ``start_step < out_steps[j] <= n_steps`` and ``final`` (layout ``FINAL_*``) with the state after
    the last step, from which the quasi-static kernel can continue the run, or this one: with
    ``start_step`` > 0 the run resumes from ``start``, another run's ``final`` after that many
    steps, and gives the same bits as a run from the start.
    """
    sc = sinter_constants(p)
    hc = heat_constants(p)
    r_ref = p[L.RADIUS]
    mass = p[L.MASS]
    k2max = p[L.K2MAX]
    kc = p[L.KC]
    phi_f = p[L.PHI_F]
    gamma_n = p[L.DAMPING]
    f_s = p[L.SINTER_ADHESION]
    diameter = r_ref  # D = 2 R* with the reference radius: the sinter laws' constants
    pull = f_s * diameter
    inv_f_s = 1.0 / f_s
    half_dt_over_m = 0.5 * dt / mass

    temp_1 = p[L.T_INITIAL]
    temp_2 = temp_1
    rad_1, rad_2, k1 = thermal_state(hc, temp_1, temp_2)
    delta_star, dk = plastic_limits(k1, k2max, phi_f, diameter)

    x = 0.5 * (rad_1 + rad_2 - p[L.OVERLAP0])
    v = 0.0
    delta = rad_1 + rad_2 - 2.0 * x
    delta_p = p[L.PLASTIC0]
    theta = 0.0  # paper law: the previous Newton solution
    w_fp = math.nan  # mercurydpm law: the previous Frenkel-Pokluda cube root
    regime = L.REGIME_NONE
    absorbed = 0.0
    stored = 0.0
    convected = 0.0
    radiated = 0.0
    n_out = out_steps.shape[0]
    j = 0
    force = 0.0
    first = 0
    if start_step > 0:
        x = start[L.FINAL_HALF_DISTANCE]
        v = start[L.FINAL_VELOCITY]
        delta_p = start[L.FINAL_PLASTIC]
        temp_1 = start[L.FINAL_T1]
        temp_2 = start[L.FINAL_T2]
        absorbed = start[L.FINAL_ABSORBED]
        convected = start[L.FINAL_CONVECTED]
        radiated = start[L.FINAL_RADIATED]
        stored = start[L.FINAL_STORED]
        force = start[L.FINAL_FORCE]
        theta = start[L.FINAL_THETA]
        w_fp = start[L.FINAL_W_FP]
        regime = int(start[L.FINAL_REGIME])
        if hc.on:  # what the last step's after-force hook left (without heat: the start's values)
            rad_1, rad_2, k1 = thermal_state(hc, temp_1, temp_2)
            delta_star, dk = plastic_limits(k1, k2max, phi_f, diameter)
        delta = rad_1 + rad_2 - 2.0 * x
        first = start_step + 1
        while j < n_out and out_steps[j] <= start_step:
            j += 1  # rows up to the start belong to the run that reached it

    for step in range(first, n_steps + 1):
        # ---- forces (the initial evaluation at rest for step == 0) ----------------------------
        if step > 0:
            v += force * half_dt_over_m
            x += v * dt
            delta = rad_1 + rad_2 - 2.0 * x
            if x <= 0.0:
                return L.STATUS_CROSSED  # the centres met: no pair any more (and l = 2x = 0)
        force = 0.0
        if delta > 0.0:
            f_el, delta_p, k2hat, cohesive = elastic_force(delta, delta_p, k1, kc, delta_star, dk)
            v_n = 2.0 * v  # relative normal velocity, positive when separating
            f_n = f_el - gamma_n * v_n
            if law == L.LAW_PAPER:
                rate, regime, theta = paper_sinter_rate(delta, r_ref, sc.x_jkr, sc.x_visc, sc.paper_ve,
                                                        sc.k_rate, theta)
                delta_p += rate * dt
            else:
                gain, regime, w_fp = mercurydpm_sinter_gain(delta, sc, w_fp)
                if law == L.LAW_MERCURYDPM_STABLE and not cohesive:
                    # Backward Euler, coupled: f_n is linear in delta_p with slope -k2hat, so the
                    # implicit update scales the force by 1/(1 + lam), lam = g k2hat dt / f_s, and the
                    # kick uses that same force. For lam >> 1 the contact acts as the dashpot
                    # f_s/g of the continuous law (no dt-dependent stiffness), for lam << 1 it is the
                    # explicit update; stable for any lam.
                    f_n = f_n / (1.0 + gain * k2hat * inv_f_s * dt)
                delta_p += gain * f_n * inv_f_s * dt
            force = f_n - pull
            if delta_p < 0.0:
                delta_p = 0.0
            elif delta_p >= delta_star:
                delta_p = delta_star
                regime = L.REGIME_CAP
        else:
            delta_p = 0.0  # the contact is forgotten
            regime = L.REGIME_NONE

        # ---- after-force hook: heat, thermal expansion, softening -----------------------------
        if hc.on and step > 0:
            t0 = (step - 1) * dt
            e_in_1 = 0.0
            e_in_2 = 0.0
            on = pulse_overlap(t0, t0 + dt, hc.pulse_start, hc.pulse_duration)
            if on > 0.0:
                q1, q2 = laser_powers(hc, delta, rad_1, rad_2, table)
                e_in_1 = q1 * on
                e_in_2 = q2 * on
            de1, de2, conv, rad = exponential_euler_heat(hc, temp_1, temp_2, rad_1, rad_2, delta, 2.0 * x,
                                                         e_in_1, e_in_2, dt)
            temp_1 += de1 / hc.mcp
            temp_2 += de2 / hc.mcp
            absorbed += e_in_1 + e_in_2
            stored += de1 + de2
            convected += conv
            radiated += rad
            rad_1, rad_2, k1 = thermal_state(hc, temp_1, temp_2)
            delta_star, dk = plastic_limits(k1, k2max, phi_f, diameter)

        if step > 0:
            v += force * half_dt_over_m

        # ---- output: the state after `step` completed steps ---------------------------------
        while j < n_out and out_steps[j] == step:
            # NaN propagates, so checking at output rows suffices
            if not write_row(rows[j], delta, 0.5 * (rad_1 + rad_2), temp_1, temp_2, delta_p, regime,
                             absorbed, stored, convected, radiated):
                return L.STATUS_NONFINITE
            j += 1
    final[L.FINAL_HALF_DISTANCE] = x
    final[L.FINAL_VELOCITY] = v
    final[L.FINAL_PLASTIC] = delta_p
    final[L.FINAL_T1] = temp_1
    final[L.FINAL_T2] = temp_2
    final[L.FINAL_ABSORBED] = absorbed
    final[L.FINAL_CONVECTED] = convected
    final[L.FINAL_RADIATED] = radiated
    final[L.FINAL_STORED] = stored
    final[L.FINAL_FORCE] = force
    final[L.FINAL_THETA] = theta
    final[L.FINAL_W_FP] = w_fp
    final[L.FINAL_REGIME] = regime
    return L.STATUS_OK


@njit(parallel=True, cache=True, error_model="numpy")
def run_batch(P, law, dt, n_steps, out_steps, table, rows, final, status, start_steps, start):
    """Integrate every row of ``P`` into the caller's arrays; see :func:`sintercal.engine.simulate`.

    Parameters
    ----------
    P : ndarray[N, N_PARAMS]
        Parameter matrix (:mod:`.layout`).
    law : int
        ``LAW_*`` code.
    dt : float
        Time step [s].
    n_steps : ndarray[N] of int64
        Each sample's step count (rows at later steps are left as they are).
    out_steps : ndarray[K] of int64
        Completed-step counts of the output rows, increasing.
    table : tuple
        ``(r0, dr, e1, e2)`` absorbed fractions on the grid r = r0 + k dr of r = delta / (R1 + R2).
    rows : ndarray[N, K, N_ROW]
        Filled with the output rows (columns ``ROW_*``).
    final : ndarray[N, N_FINAL]
        Filled with each sample's state after its last step.
    status : ndarray[N] of int64
        Filled with each sample's ``STATUS_*`` code.
    start_steps : ndarray[N] of int64
        Each sample's completed steps before this call: 0 from the scene's start, otherwise the
        run resumes from ``start[i]`` (rows at later steps only).
    start : ndarray[N, N_FINAL]
        The state to resume from (a previous call's ``final``; unread where ``start_steps`` is 0).
    """
    for i in prange(P.shape[0]):
        status[i] = _run_one(P[i], law, dt, n_steps[i], out_steps, table, rows[i], final[i], start_steps[i],
                             start[i])
