"""Contact-law kernels of the sintering pair (numba, scalar, pure).

``mercurydpm_*`` follow MercuryDPM's SinterLin species with VISCOELASTIC_CONTACT operation for
operation (docs/model.md section 2); ``paper_*`` implement the paper's Eq. 7-24 with the
corrections of docs/model.md sections 3 and 8. All lengths in m, forces in N, stiffnesses in N/m.
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .heat import heat_constants, thermal_state
from .layout import (
    COMPLIANCE,
    FLUIDITY,
    K2MAX,
    OVERLAP0,
    PHI_F,
    RADIUS,
    REGIME_ADHESIVE,
    REGIME_CAP,
    REGIME_VISCOELASTIC,
    REGIME_VISCOUS,
    SEPARATION,
    SINTER_TYPE,
    SINTER_ADHESION,
    SINTER_VISCOELASTIC,
    SURFACE_TENSION,
    T_INITIAL,
)

PI = math.pi
TWO_POW_ONE_THIRD = 2.0 ** (1.0 / 3.0)
TWO_POW_MINUS_FIVE_THIRDS = 2.0 ** (-5.0 / 3.0)
CBRT_16 = 16.0 ** (1.0 / 3.0)
FOUR_CBRT_2 = 4.0 * TWO_POW_ONE_THIRD
VE_A = (63.0 * PI**3 / 16.0) ** (2.0 / 7.0)
VISC_PREFACTOR = (63.0 * PI**3) ** 0.2
PAPER_VISC_PREFACTOR = (63.0 * PI**3 / 64.0) ** 0.2
PAPER_VE_PREFACTOR = (4.0 / 7.0) * (63.0 * PI**3 / 16.0)
CBRT_GUESS_TOL = 1e-6  # relative move of a cube-root guess beyond which the library root is taken


@njit(cache=True, inline="always", error_model="numpy")
def plastic_limits(k1, k2max, phi_f, diameter):
    """Fluid limit delta* [m] and slope dk [1/m] of the unloading-stiffness interpolation."""
    delta_star = k2max / (k2max - k1) * phi_f * diameter
    dk = (k2max / k1 - 1.0) / delta_star
    return delta_star, dk


@njit(cache=True, inline="always", error_model="numpy")
def elastic_force(delta, delta_p, k1, kc, delta_star, dk):
    """SinterLin elastic-plastic-cohesive force (docs/model.md section 2, steps 2-4).

    Returns
    -------
    f_el : float
        Elastic force [N] (positive repulsive).
    delta_p : float
        Plastic overlap after the loading-branch history maximum and the cohesive limit [m].
    k2hat : float
        Unloading stiffness [N/m].
    cohesive : bool
        True when the cohesive limit ``-kc * delta`` was hit (then f_el does not depend on delta_p).
    """
    # history maximum on the loading curve dp_load = dk delta^2 / (1 + dk delta), compared without
    # the division: off the loading curve (unloading, sintering) the step then takes none
    if dk * delta * delta > delta_p * (1.0 + dk * delta):
        delta_p = max(delta_p, min(dk * delta * delta / (1.0 + dk * delta), delta_star))
    k2hat = k1 * (1.0 + dk * delta_p)
    f_el = k2hat * (delta - delta_p)
    cohesive = False
    if f_el < -kc * delta:
        delta_p = (1.0 + kc / k2hat) * delta
        f_el = -kc * delta
        cohesive = True
    return f_el, delta_p, k2hat, cohesive


#: Per-sample constants of the sinter laws, computed once per run by :func:`sinter_constants`.
SinterConstants = namedtuple("SinterConstants", (
    "sinter_type",     # SINTER_* code (mercurydpm law)
    "two_over_r_eff",  # 2 / R* [1/m]: (a/R*)^2 = 2 delta / R*
    "jkr2",            # (a0/R*)^2 of the JKR threshold [-]
    "visc2",           # (a_v/R*)^2 of the switch to Frenkel-Pokluda [-]
    "ve_coeff",        # c = R* A B K^(2/7) [m] of the visco-elastic rate
    "eight_over_ve",   # 8 / c [1/m]
    "fp_a",            # 576 2^(-5/3) C1 gamma [1/s] (Frenkel-Pokluda prefactor)
    "fp_b",            # 2 R* 16^(1/3) [m] (Frenkel-Pokluda, first term)
    "x_jkr",           # paper law: Eq. 11 JKR neck ratio [-]
    "x_visc",          # paper law: stage-2/stage-3 crossing [-]
    "paper_ve",        # paper law: (4/7) C1 gamma (63 pi^3/16) (delta_c/R0)^2 [m/s]
    "k_rate",          # paper law: 8 gamma C1 / R0 [1/s]
))


@njit(cache=True, inline="always", error_model="numpy")
def sinter_constants(p):
    """The :data:`SinterConstants` of one parameter row ``p`` (layout :mod:`.layout`).

    The laws' R0 is the reference radius (thermal expansion moves the geometry, not the laws).
    """
    r_ref = p[RADIUS]
    r_eff = 0.5 * r_ref
    gamma = p[SURFACE_TENSION]
    fluidity = p[FLUIDITY]
    delta_c = p[SEPARATION]
    ve_coeff = r_eff * VE_A * (delta_c / r_eff) ** (2.0 / 7.0) * (fluidity * gamma / r_eff) ** (2.0 / 7.0)
    return SinterConstants(
        int(p[SINTER_TYPE]), 2.0 / r_eff,
        (9.0 * PI * p[COMPLIANCE] * gamma / r_eff) ** (2.0 / 3.0),
        (VISC_PREFACTOR * (delta_c / (4.0 * r_eff)) ** 0.4) ** 2,
        ve_coeff, 8.0 / ve_coeff,
        576.0 * TWO_POW_MINUS_FIVE_THIRDS * fluidity * gamma, 2.0 * r_eff * CBRT_16,
        (9.0 * PI * p[COMPLIANCE] * gamma / r_ref) ** (1.0 / 3.0),
        PAPER_VISC_PREFACTOR * (delta_c / r_ref) ** 0.4,
        PAPER_VE_PREFACTOR * fluidity * gamma * (delta_c / r_ref) ** 2,
        8.0 * gamma * fluidity / r_ref,
    )


@njit(cache=True, inline="always", error_model="numpy")
def frenkel_pokluda_gain(a2, k, w_guess):
    """MercuryDPM's Frenkel-Pokluda rate per unit (f_n/f_s): d(delta_p)/dt = g * f_n/f_s [1/s].

    ``a2 = 2 delta / R* = tan(theta)^2``; ``k``: :data:`SinterConstants`. MercuryDPM writes the rate
    with cos, sin and five fractional powers of theta = atan(sqrt(a2)); with u = sqrt(1 + a2) = 1/cos
    every factor is a polynomial in u except W = cbrt((u+1)^2 (2u-1)), and 1 - cos = a2 / (u (u+1))
    exactly (no cancellation), so that

        g = fp_a u^5 (u+1)^2 [fp_b P^2 + 4 2^(1/3) a2^2 (2u-1)] / (N^2 P^4 W),

    P = (u+1)(2u-1), N = 3u^3 - 7u^2 + 7u - 1. W comes from one Halley step
    W = y (y^3 + 2z) / (2y^3 + z) from the previous step's root y = ``w_guess``: for a guess off by
    e it leaves a relative error (2/3) e^3, and a guess that the step moves by more than
    ``CBRT_GUESS_TOL`` (or a NaN guess) is replaced by the library cube root, so W is cbrt(z) to
    rounding. The Halley step's division is merged into the rate's: one square root and one
    division on the path from delta to g.

    Returns
    -------
    gain : float
        g [1/s].
    w : float
        W, the guess for the next step.
    """
    u = math.sqrt(1.0 + a2)
    u1 = u + 1.0
    tu = 2.0 * u - 1.0
    pp = u1 * tu
    z = u1 * pp
    nq = ((3.0 * u - 7.0) * u + 7.0) * u - 1.0
    u2 = u * u
    p2 = pp * pp
    num = k.fp_a * (u2 * u2 * u) * (u1 * u1) * (k.fp_b * p2 + FOUR_CBRT_2 * (a2 * a2) * tu)
    den = (nq * nq) * (p2 * p2)
    g3 = w_guess * w_guess * w_guess
    h_num = g3 + 2.0 * z
    h_den = 2.0 * g3 + z
    w = w_guess * h_num / h_den
    if abs(w - w_guess) <= CBRT_GUESS_TOL * w:
        return num * h_den / (den * w_guess * h_num), w
    w = np.cbrt(z)
    return num / (den * w), w


@njit(cache=True, inline="always", error_model="numpy")
def mercurydpm_sinter_gain(delta, k, w_guess):
    """Rate coefficient g [1/s] with d(delta_p)/dt = g * f_n / f_s, the regime code, and the
    Frenkel-Pokluda cube root W for the next call's ``w_guess`` (see :func:`frenkel_pokluda_gain`).

    Parameters
    ----------
    delta : float
        Overlap [m] (> 0).
    k : SinterConstants
        From :func:`sinter_constants`. With u = 8 delta / c the visco-elastic rate
        R* A B (2/7) K^(2/7) t_s^(-5/7) equals (2/7) c u^(-5/2) (no pow in the loop).
    """
    if k.sinter_type != SINTER_VISCOELASTIC:
        return 0.0, REGIME_ADHESIVE, w_guess
    a2 = delta * k.two_over_r_eff  # (a/R*)^2; both comparisons strict, in MercuryDPM's order
    if a2 < k.jkr2:
        return 0.0, REGIME_ADHESIVE, w_guess
    if a2 > k.visc2:
        gain, w = frenkel_pokluda_gain(a2, k, w_guess)
        return gain, REGIME_VISCOUS, w
    u = delta * k.eight_over_ve
    return (2.0 / 7.0) * k.ve_coeff / (u * u * math.sqrt(u)), REGIME_VISCOELASTIC, w_guess


# ----------------------------------------------------------------------------------------------
# Paper law: the neck ratio x = a/R0 = sqrt(delta/R0) follows the active stage's growth law.
# ----------------------------------------------------------------------------------------------

@njit(cache=True, inline="always", error_model="numpy")
def pokluda_neck(theta):
    """Eq. 24: a/R0 = sin(theta) [4 / ((1+cos)^2 (2-cos))]^(1/3), and d(a/R0)/d(theta)."""
    c = math.cos(theta)
    s = math.sin(theta)
    g = (4.0 / ((1.0 + c) ** 2 * (2.0 - c))) ** (1.0 / 3.0)
    dg = g * (2.0 * s / (1.0 + c) - s / (2.0 - c)) / 3.0
    return s * g, c * g + s * dg


@njit(cache=True, inline="always", error_model="numpy")
def pokluda_theta_rate(theta, k_rate):
    """Pokluda's d(theta)/dt [1/s] (the form that Eq. 21 misprints), with k_rate = 8 gamma C1 / R0."""
    c = math.cos(theta)
    s = math.sin(theta)
    return k_rate * TWO_POW_MINUS_FIVE_THIRDS * c * s * (2.0 - c) ** (1.0 / 3.0) / (
        (1.0 - c) * (1.0 + c) ** (1.0 / 3.0))


@njit(cache=True, error_model="numpy")
def pokluda_theta_of_neck(x, theta_guess):
    """Invert Eq. 24 for theta in (0, pi/2] by safeguarded Newton iteration."""
    lo, hi = 0.0, 0.5 * math.pi
    theta = min(max(theta_guess, 1e-12), hi)
    for _ in range(60):
        f, df = pokluda_neck(theta)
        r = f - x
        if r > 0.0:
            hi = theta
        else:
            lo = theta
        step = r / df if df > 0.0 else 0.0
        new = theta - step
        if not (lo < new < hi):
            new = 0.5 * (lo + hi)
        if abs(new - theta) <= 1e-15 * max(1.0, theta):
            return new
        theta = new
    return theta


@njit(cache=True, error_model="numpy")
def paper_sinter_rate(delta, radius, x_jkr, x_visc, ve_rate_coeff, k_rate, theta_guess):
    """d(delta_p)/dt [m/s] of the paper law, its regime, and theta (for the next Newton guess).

    Parameters
    ----------
    delta : float
        Overlap [m] (> 0).
    radius : float
        Particle radius R0 [m].
    x_jkr : float
        Eq. 11 JKR neck ratio; no growth below it.
    x_visc : float
        Crossing of the stage-2 (Eq. 12) and small-angle stage-3 (Eq. 22) laws,
        (63 pi^3 / 64)^(1/5) (delta_c/R0)^(2/5).
    ve_rate_coeff : float
        (4/7) C1 gamma (63 pi^3/16) (delta_c/R0)^2 [m/s]: on Eq. 12, d(R0 x^2)/dt = coeff / x^5.
    k_rate : float
        8 gamma C1 / R0 [1/s] of Eq. 21/22.
    """
    xx = delta / radius
    x = math.sqrt(xx)
    if x < x_jkr:
        return 0.0, REGIME_ADHESIVE, theta_guess
    if x <= x_visc:
        return ve_rate_coeff / (xx * xx * x), REGIME_VISCOELASTIC, theta_guess
    if x >= TWO_POW_ONE_THIRD:
        return 0.0, REGIME_CAP, 0.5 * math.pi
    theta = pokluda_theta_of_neck(x, theta_guess if theta_guess > 0.0 else x)
    _, dx_dtheta = pokluda_neck(theta)
    x_dot = dx_dtheta * pokluda_theta_rate(theta, k_rate)
    return 2.0 * radius * x * x_dot, REGIME_VISCOUS, theta


# ----------------------------------------------------------------------------------------------
# Initial state
# ----------------------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy")
def equilibrium_plastic_overlap(P, out):
    """Fill ``out[N]`` with the initial plastic overlap [m] at which the pair rests in balance.

    A measured initial neck is a formed, relaxed neck; starting it with delta_p = 0 would make the pair
    spring apart (the elastic force k1 delta_0 far exceeds the pull f_s D). Solves
    k1 (1 + dk p) (delta_0 - p) = f_s D for p in [0, min(delta_0, delta*)] with k1 = k1(T_initial),
    the stiffness and limits the kernels start from.
    """
    for i in range(P.shape[0]):
        p = P[i]
        t0 = p[T_INITIAL]
        _, _, k1 = thermal_state(heat_constants(p), t0, t0)
        diameter = p[RADIUS]  # 2 R* for equal spheres
        delta_star, dk = plastic_limits(k1, p[K2MAX], p[PHI_F], diameter)
        d0 = p[OVERLAP0]
        # -dk q^2 + (dk d0 - 1) q + (d0 - pull/k1) = 0: the roots bracket [-1/dk, d0]; the physical
        # one is the larger, just below d0 (written in the cancellation-free form 2c / (-b + disc))
        a = -dk
        b = dk * d0 - 1.0
        c = d0 - p[SINTER_ADHESION] * diameter / k1
        disc = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
        q = 2.0 * c / (-b + disc) if b < 0.0 else (-b - disc) / (2.0 * a)
        out[i] = min(max(min(q, delta_star), 0.0), d0)
