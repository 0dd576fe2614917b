"""Lumped heat balance of the pair (numba, scalar, pure): docs/model.md section 4, Eq. 1-4 and 27.

Temperatures in kelvin throughout (radiation needs absolute temperature), powers in W, energies in J.
"""

import math
from collections import namedtuple

from numba import njit

from . import layout as L

PI = math.pi
STEFAN_BOLTZMANN = 5.670374419e-8  # W/(m^2 K^4)


@njit(cache=True, inline="always", error_model="numpy")
def surface_losses(temperature, area, h, emissivity, t_fluid, t_env):
    """Convective and radiative power gained by a particle [W] (negative when it loses heat)."""
    q_conv = h * area * (t_fluid - temperature)
    t2 = temperature * temperature
    e2 = t_env * t_env
    q_rad = emissivity * STEFAN_BOLTZMANN * area * (e2 * e2 - t2 * t2)
    return q_conv, q_rad


@njit(cache=True, inline="always", error_model="numpy")
def pulse_overlap(t0, t1, start, duration):
    """Length [s] of the part of the step [t0, t1] that lies inside the pulse [start, start+duration]."""
    return max(0.0, min(t1, start + duration) - max(t0, start))


@njit(cache=True, inline="always", error_model="numpy")
def absorbed_fractions(r, r0, dr, e1, e2):
    """Linear interpolation of the tabulated absorbed fractions at r = delta/(2R) (clamped ends)."""
    n = e1.shape[0]
    s = (r - r0) / dr
    if s <= 0.0:
        return e1[0], e2[0]
    if s >= n - 1:
        return e1[n - 1], e2[n - 1]
    k = int(s)
    w = s - k
    return e1[k] + w * (e1[k + 1] - e1[k]), e2[k] + w * (e2[k + 1] - e2[k])


@njit(cache=True, inline="always", error_model="numpy")
def softened_stiffness(k1, temperature, t_melt, t_var):
    """Eq. 8: k1(T) = k1/2 [1 + tanh((T_melt - T)/T_var)] [N/m]; t_var <= 0 disables softening."""
    if t_var <= 0.0:
        return k1
    return 0.5 * k1 * (1.0 + math.tanh((t_melt - temperature) / t_var))


@njit(cache=True, inline="always", error_model="numpy")
def relaxation_factor(z):
    """phi(z) = (1 - exp(-z)) / z: the exponential-Euler factor for a relaxation over z = lam dt / (m c_p)."""
    if z < 1e-2:  # Taylor series; truncation error z^5/720 < 1.4e-13 (no transcendental call)
        return 1.0 - z * (0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0 - z * (1.0 / 120.0))))
    return -math.expm1(-z) / z


@njit(cache=True, inline="always", error_model="numpy")
def neck_conductance(k_cond, rad_1, rad_2, delta):
    """Conductance of the neck [W/K]: k (2 pi R* delta) / l with l = R1 + R2 - delta the centre distance."""
    if delta <= 0.0:
        return 0.0
    r_star = rad_1 * rad_2 / (rad_1 + rad_2)
    return k_cond * (2.0 * math.pi * r_star * delta) / (rad_1 + rad_2 - delta)


@njit(cache=True, inline="always", error_model="numpy")
def lag_step(tn0, t0, t1, h, tau):
    """First-order lag dTn/dt = (T - Tn)/tau over a step h in which T moves linearly from t0 to t1.

    Exact for that drive and stable for any h/tau: Tn(h) = T1 - (T1 - T0) phi(z) + (Tn0 - T0) e^-z,
    z = h/tau, phi(z) = (1 - e^-z)/z; tau <= 0 is no lag (Tn = T).
    """
    if tau <= 0.0:
        return t1
    z = h / tau
    return t1 - (t1 - t0) * relaxation_factor(z) + (tn0 - t0) * math.exp(-z)


#: Per-sample constants of the heat balance, thermal expansion and softening (:func:`heat_constants`).
HeatConstants = namedtuple("HeatConstants", (
    "on",            # True: integrate temperatures and expansion; False: isothermal
    "radius",        # reference radius R0 at t_ref [m]
    "expansion",     # linear thermal expansion alpha [1/K]
    "t_ref",         # reference temperature of R0 [K]
    "k1",            # loading stiffness k1 at low temperature [N/m]
    "t_melt",        # melting temperature of k1(T) [K]
    "t_var",         # softening range of k1(T) [K]; <= 0 disables softening
    "mcp",           # heat capacity of one particle m c_p [J/K]
    "conductivity",  # k_cond [W/(m K)]
    "convection",    # h [W/(m^2 K)]
    "emissivity",    # epsilon [-]
    "t_fluid",       # fluid temperature of convection [K]
    "t_env",         # radiative environment temperature [K]
    "laser_power",   # absorbed-power scale gain E_in / t_L [W]
    "pulse_start",   # [s]
    "pulse_duration",  # [s]
))


@njit(cache=True, inline="always", error_model="numpy")
def irradiated_power(p):
    """Irradiated power E_in / t_L [W] of the pulse of one parameter row ``p`` (layout :mod:`.layout`)."""
    return p[L.LASER_ENERGY] / p[L.PULSE_DURATION]


@njit(cache=True, inline="always", error_model="numpy")
def laser_power(p):
    """Absorbed-power scale gain E_in / t_L [W] of one parameter row ``p`` (layout :mod:`.layout`)."""
    # (gain E_in) / t_L, not gain (E_in / t_L): the paper model's curves keep their bits
    return p[L.LASER_GAIN] * p[L.LASER_ENERGY] / p[L.PULSE_DURATION]


@njit(cache=True, inline="always", error_model="numpy")
def heat_constants(p):
    """The :data:`HeatConstants` of one parameter row ``p`` (layout :mod:`.layout`)."""
    return HeatConstants(
        p[L.HEAT] > 0.5, p[L.RADIUS], p[L.EXPANSION], p[L.T_REF], p[L.K1], p[L.T_MELT], p[L.T_VAR],
        p[L.MASS] * p[L.HEAT_CAPACITY], p[L.CONDUCTIVITY], p[L.CONVECTION], p[L.EMISSIVITY], p[L.T_FLUID],
        p[L.T_ENV], laser_power(p), p[L.PULSE_START],
        p[L.PULSE_DURATION])


@njit(cache=True, inline="always", error_model="numpy")
def thermal_state(hc, t1, t2):
    """Radii [m] of the two particles and the softened stiffness k1(T) [N/m] at temperatures t1, t2 [K].

    Linear thermal expansion of each particle from R0 at t_ref; Eq. 8 softening at the mean
    temperature. Isothermal runs (``hc.on`` false) keep R0 and k1.
    """
    if not hc.on:
        return hc.radius, hc.radius, hc.k1
    rad_1 = hc.radius * (1.0 + hc.expansion * (t1 - hc.t_ref))
    rad_2 = hc.radius * (1.0 + hc.expansion * (t2 - hc.t_ref))
    return rad_1, rad_2, softened_stiffness(hc.k1, 0.5 * (t1 + t2), hc.t_melt, hc.t_var)


@njit(cache=True, inline="always", error_model="numpy")
def pair_heat_flows(hc, t1, t2, rad_1, rad_2, delta, gap):
    """Heat flows of the pair [W] and the neck conductance [W/K].

    Parameters
    ----------
    hc : HeatConstants
    t1, t2 : float
        Temperatures [K].
    rad_1, rad_2 : float
        Current radii [m].
    delta, gap : float
        Overlap [m] and centre distance [m] (the neck conducts over the centre distance).

    Returns
    -------
    qc1, qr1, qc2, qr2 : float
        Convective and radiative power gained by each particle [W].
    q12 : float
        Conduction from particle 2 into particle 1 [W] (0 without contact).
    g_cond : float
        Neck conductance k_cond pi a^2 / gap with a^2 = 2 R* delta [W/K] (0 without contact).
    """
    qc1, qr1 = surface_losses(t1, 4.0 * PI * rad_1 * rad_1, hc.convection, hc.emissivity, hc.t_fluid, hc.t_env)
    qc2, qr2 = surface_losses(t2, 4.0 * PI * rad_2 * rad_2, hc.convection, hc.emissivity, hc.t_fluid, hc.t_env)
    g_cond = 0.0
    q12 = 0.0
    if delta > 0.0:
        r_star = rad_1 * rad_2 / (rad_1 + rad_2)
        q12 = hc.conductivity * (t2 - t1) * (2.0 * PI * r_star * delta) / gap
        g_cond = hc.conductivity * (2.0 * PI * r_star * delta) / gap
    return qc1, qr1, qc2, qr2, q12, g_cond


@njit(cache=True, inline="always", error_model="numpy")
def laser_powers(hc, delta, rad_1, rad_2, table):
    """Laser power absorbed by each particle during the pulse [W].

    ``table = (r0, dr, e1, e2)``: absorbed fractions on the grid r = r0 + k dr of r = delta / (R1 + R2).
    """
    e1, e2 = absorbed_fractions(delta / (rad_1 + rad_2), table[0], table[1], table[2], table[3])
    return hc.laser_power * e1, hc.laser_power * e2


@njit(cache=True, inline="always", error_model="numpy")
def exponential_euler_heat(hc, t1, t2, rad_1, rad_2, delta, gap, e_in_1, e_in_2, dt):
    """One exponential-Euler step of the pair's heat balance.

    Each particle relaxes with its own conductance lam [W/K] (convection + linearised radiation +
    neck conduction): exact for Newton cooling and stable for any dt; the laser energies e_in_1,
    e_in_2 [J] of the step enter exactly. The same factors feed the ledger, so
    absorbed = stored + convected + radiated to rounding.

    Returns
    -------
    de1, de2 : float
        Energy gained by each particle over the step [J].
    convected, radiated : float
        Energy lost to convection and radiation over the step [J].
    """
    qc1, qr1, qc2, qr2, q12, g_cond = pair_heat_flows(hc, t1, t2, rad_1, rad_2, delta, gap)
    area_1 = 4.0 * PI * rad_1 * rad_1
    area_2 = 4.0 * PI * rad_2 * rad_2
    radiative = 4.0 * hc.emissivity * STEFAN_BOLTZMANN
    phi_1 = relaxation_factor((hc.convection * area_1 + radiative * area_1 * t1 ** 3 + g_cond) * dt / hc.mcp)
    phi_2 = relaxation_factor((hc.convection * area_2 + radiative * area_2 * t2 ** 3 + g_cond) * dt / hc.mcp)
    phi_c = 0.5 * (phi_1 + phi_2)  # one factor for the exchange, so conduction conserves energy
    de1 = ((qc1 + qr1) * phi_1 + q12 * phi_c) * dt + e_in_1
    de2 = ((qc2 + qr2) * phi_2 - q12 * phi_c) * dt + e_in_2
    return de1, de2, -(qc1 * phi_1 + qc2 * phi_2) * dt, -(qr1 * phi_1 + qr2 * phi_2) * dt
