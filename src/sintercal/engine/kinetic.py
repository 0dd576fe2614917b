"""Kinetic pair model: quasi-static viscous sintering with a temperature-dependent viscosity.

No inertia, no contact spring: at the forces of these pairs (adhesive pull ~ pN, masses ~ ng) the
overdamped limit is the physical one, and the neck simply follows viscous sintering. The neck is
described by Pokluda's sintering angle theta (Pokluda, Bellehumeur & Vlachopoulos 1997; the paper's
Eq. 21 in its corrected form, model.md section 3):

    d theta/dt = gamma / (eta(T_n) R0) * 2^(-5/3) cos(theta) sin(theta) (2 - cos theta)^(1/3)
                 / [(1 - cos theta) (1 + cos theta)^(1/3)],

    a / R0 = sin(theta) [4 / ((1 + cos theta)^2 (2 - cos theta))]^(1/3)          (Eq. 24),

i.e. the paper's 8 gamma C1 / R0 with the fluidity C1 = 1/(8 eta) (its "Gamma/eta = 8 C1 gamma"). The
small-angle limit is Frenkel's stage, theta^2 = gamma t / (eta R0); the end state theta = pi/2 is one
sphere of radius 2^(1/3) R0, a/R0 = 2^(1/3). The viscosity eta(T) is Arrhenius or WLF
(:mod:`.viscosity`), evaluated at the neck temperature T_n = (T_n1 + T_n2)/2, where each particle's
T_ni lags its lumped temperature T_i with the time constant tau = l^2/alpha (alpha = k/(rho c_p);
``neck_lag_length`` l = 0: no lag, T_ni = T_i).

Heat is the engine's lumped balance (:mod:`.heat`: convection, radiation, neck conduction through
pi a^2 over the centre distance, laser power gain E_in/t_L e_i(delta/2R)), with delta = R0 (a/R0)^2
so that the output neck ratio is sqrt(delta/R0) as for the other laws.

Integration: the explicit Runge-Kutta pair of Bogacki & Shampine (1989; order 3, embedded order 2,
FSAL) on (theta, T1, T2, ledger), adaptive with the case's ``integration.quasistatic.rtol``, the laser
pulse's start and end as segment boundaries, cubic Hermite output at the requested times. The lag
states are advanced exactly for a temperature that varies linearly over each stage (:func:`.heat.lag_step`,
stable for any tau). The ledger quadratures are integrated with the same stages, so absorbed =
stored + convected + radiated holds to rounding (a linear invariant of the ODE).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numba import njit, prange

from ..errors import InputError
from . import layout as L
from .stepping import (clipped_step, finite_error, grown_step, hermite_point, pulse_segments, scaled_error, segment,
                       segment_first_step, shrunk_step)
from .contact import (PAPER_VISC_PREFACTOR, TWO_POW_ONE_THIRD, pokluda_neck, pokluda_theta_of_neck,
                      pokluda_theta_rate)
from .heat import absorbed_fractions, irradiated_power, lag_step, laser_power, neck_conductance, surface_losses
from .result import SimulationResult
from .viscosity import VISCOSITY_LAWS, viscosity

log = logging.getLogger(__name__)

PI = math.pi
HALF_PI = 0.5 * math.pi
#: the staged law's crossing is kept below the end state 2^(1/3), where dx/dtheta vanishes
STAGED_X_MAX = 1.2

# the kinetic law's own columns of the parameter matrix (SI), after the shared ones of :mod:`.layout`
(THETA0,           # initial Pokluda angle theta_0 [rad]
 VISCOSITY_LAW,    # VISCOSITY_* code of :mod:`.viscosity`
 VISCOSITY,        # eta at the law's reference temperature [Pa s]
 T_VISCOSITY,      # the viscosity law's reference temperature (Arrhenius T_ref, WLF T_g) [K]
 ACTIVATION,       # Arrhenius activation energy [J/mol]
 WLF_C1,           # WLF C1 [-]
 WLF_C2,           # WLF C2 [K]
 NECK_LAG_TIME,    # tau = l^2 / alpha of the neck temperature [s]
 NECK_HEATING,     # H, the neck zone's excess per absorbed beam watt [K/W]
 X_VISC,           # staged neck law: crossing a/R0 of the visco-elastic stage; <= 0: pokluda throughout
 VE_FACTOR,        # staged neck law: d(x^7)/dt = VE_FACTOR gamma / (eta R0) [-]
 _END) = range(L.N_PARAMS, L.N_PARAMS + 12)
N_COLUMNS = _END - L.N_PARAMS
#: neck laws (``contact.neck_law``); X_VISC <= 0 is pokluda throughout
NECK_LAWS = ("pokluda", "staged")

# state: theta, T1, T2, absorbed, convected, radiated (explicit RK); the lag states ride alongside
N_Y = 6
# per-sample statistics
KSTAT_STEPS, KSTAT_REJECTED, N_KSTATS = range(3)

# Bogacki-Shampine 3(2)
_E1, _E2, _E3, _E4 = -5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0


@njit(cache=True, inline="always", error_model="numpy")
def _absorbed_shares(y, x, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2):
    """Absorbed fractions e_1, e_2 [-] of the beam at state y with neck ratio x (0 off the pulse)."""
    if not laser_on:
        return 0.0, 0.0
    r0 = p[L.RADIUS]
    rad_1 = r0 * (1.0 + p[L.EXPANSION] * (y[1] - p[L.T_REF]))
    rad_2 = r0 * (1.0 + p[L.EXPANSION] * (y[2] - p[L.T_REF]))
    return absorbed_fractions(r0 * x * x / (rad_1 + rad_2), tab_r0, tab_dr, tab_e1, tab_e2)


# _neck_targets, _rates and _write are called, not inlined: inlined at their call sites they
# doubled the kernel's compile time, which outweighs their call overhead in a kernel this fast
@njit(cache=True, error_model="numpy")
def _neck_targets(y, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2):
    """The temperatures [K] each particle's neck zone relaxes to: T_i + H (E_in/t_L) e_i, the
    particle's absorbed share of the irradiated power times H = neck_heating [K/W]."""
    if p[NECK_HEATING] <= 0.0 or not laser_on:
        return y[1], y[2]
    x, _ = pokluda_neck(min(y[0], HALF_PI))
    e1, e2 = _absorbed_shares(y, x, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
    # the zone sees the beam itself, not the bulk's reconciliation factor laser_gain
    h = p[NECK_HEATING] * irradiated_power(p)
    return y[1] + h * e1, y[2] + h * e2


@njit(cache=True, error_model="numpy")
def _rates(y, tn1, tn2, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2, f):
    """f = dy/dt at state y with neck temperatures tn1, tn2 [K]; returns the neck ratio a/R0."""
    r0 = p[L.RADIUS]
    theta = min(y[0], HALF_PI)
    x, dx_dtheta = pokluda_neck(theta)
    eta = viscosity(int(p[VISCOSITY_LAW]), 0.5 * (tn1 + tn2), p[VISCOSITY], p[T_VISCOSITY], p[ACTIVATION], p[WLF_C1],
                    p[WLF_C2])
    if x < p[X_VISC]:
        # the paper's visco-elastic stage (Eq. 12, C1 = 1/(8 eta)): d(x^7)/dt = VE_FACTOR gamma / (eta R0)
        f[0] = p[VE_FACTOR] * p[L.SURFACE_TENSION] / (eta * r0) / (7.0 * x ** 6) / dx_dtheta
    else:
        f[0] = pokluda_theta_rate(theta, p[L.SURFACE_TENSION] / (eta * r0)) if theta < HALF_PI else 0.0
    for i in range(1, N_Y):
        f[i] = 0.0
    if p[L.HEAT] > 0.5:
        t1 = y[1]
        t2 = y[2]
        rad_1 = r0 * (1.0 + p[L.EXPANSION] * (t1 - p[L.T_REF]))
        rad_2 = r0 * (1.0 + p[L.EXPANSION] * (t2 - p[L.T_REF]))
        delta = r0 * x * x
        qc1, qr1 = surface_losses(t1, 4.0 * PI * rad_1 * rad_1, p[L.CONVECTION], p[L.EMISSIVITY], p[L.T_FLUID],
                                  p[L.T_ENV])
        qc2, qr2 = surface_losses(t2, 4.0 * PI * rad_2 * rad_2, p[L.CONVECTION], p[L.EMISSIVITY], p[L.T_FLUID],
                                  p[L.T_ENV])
        q12 = neck_conductance(p[L.CONDUCTIVITY], rad_1, rad_2, delta) * (t2 - t1)
        e1, e2 = _absorbed_shares(y, x, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
        e_in_1 = laser_power(p) * e1
        e_in_2 = laser_power(p) * e2
        mcp = p[L.MASS] * p[L.HEAT_CAPACITY]
        f[1] = (qc1 + qr1 + q12 + e_in_1) / mcp
        f[2] = (qc2 + qr2 - q12 + e_in_2) / mcp
        f[3] = e_in_1 + e_in_2
        f[4] = -(qc1 + qc2)
        f[5] = -(qr1 + qr2)
    return x


@njit(cache=True, error_model="numpy")
def _write(j, y, tn1, tn2, p, neck, temp1, temp2, tneck, delta_out, regime_out, ledger_out):
    theta = min(y[0], HALF_PI)
    x, _ = pokluda_neck(theta)
    neck[j] = x
    temp1[j] = y[1]
    temp2[j] = y[2]
    tneck[j] = 0.5 * (tn1 + tn2)
    delta_out[j] = p[L.RADIUS] * x * x
    regime_out[j] = (L.REGIME_CAP if theta >= HALF_PI
                     else L.REGIME_VISCOELASTIC if x < p[X_VISC] else L.REGIME_VISCOUS)
    ledger_out[j, L.LEDGER_ABSORBED] = y[3]
    ledger_out[j, L.LEDGER_STORED] = p[L.MASS] * p[L.HEAT_CAPACITY] * (y[1] + y[2] - 2.0 * p[L.T_INITIAL])
    ledger_out[j, L.LEDGER_CONVECTED] = y[4]
    ledger_out[j, L.LEDGER_RADIATED] = y[5]
    return math.isfinite(x) and math.isfinite(y[1]) and math.isfinite(y[2])


@njit(cache=True, error_model="numpy")
def _run_one(p, t_out, rtol, max_steps, tab_r0, tab_dr, tab_e1, tab_e2,
             neck, temp1, temp2, tneck, delta_out, regime_out, ledger_out, stats):
    """Integrate one pair from t = 0; returns 0 ok, 1 non-finite, 2 too many steps, 3 step underflow."""
    t_init = p[L.T_INITIAL]
    tau = p[NECK_LAG_TIME]
    y = np.zeros(N_Y)
    y[0] = p[THETA0]
    y[1] = t_init
    y[2] = t_init
    tn1 = t_init
    tn2 = t_init
    k1 = np.empty(N_Y)
    k2 = np.empty(N_Y)
    k3 = np.empty(N_Y)
    k4 = np.empty(N_Y)
    yt = np.empty(N_Y)
    ynew = np.empty(N_Y)
    # error scales: theta against 1e-2 rad plus its size, temperatures against 1 K plus their rise
    scale = np.array([1e-2, 1.0, 1.0])

    n_out = t_out.shape[0]
    t_end = t_out[n_out - 1]
    bounds, nb, has_laser = pulse_segments(0.0, t_end, p[L.PULSE_START], p[L.PULSE_DURATION],
                                           p[L.HEAT] > 0.5 and irradiated_power(p) > 0.0)
    j = 0
    while j < n_out and t_out[j] <= 0.0:
        if not _write(j, y, tn1, tn2, p, neck, temp1, temp2, tneck, delta_out, regime_out, ledger_out):
            return 1
        j += 1
    steps = 0
    rejected = 0
    h = 0.0
    for seg in range(nb - 1):
        t_a, t_b, laser_on = segment(bounds, seg, has_laser)
        if t_b <= t_a:
            continue
        t = t_a
        _rates(y, tn1, tn2, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2, k1)
        h = segment_first_step(h, t_a, t_b, 1e-4)
        h_min = 1e-14 * max(t_b, 1.0)
        while t < t_b:
            if steps >= max_steps:
                return L.STATUS_TOO_MANY_STEPS
            h = clipped_step(t, h, t_b)
            # stage 2 at t + h/2, stage 3 at t + 3h/4, with the lag advanced exactly to each
            g1, g2 = _neck_targets(y, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
            for i in range(N_Y):
                yt[i] = y[i] + 0.5 * h * k1[i]
            s1, s2 = _neck_targets(yt, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
            _rates(yt, lag_step(tn1, g1, s1, 0.5 * h, tau), lag_step(tn2, g2, s2, 0.5 * h, tau), p,
                   laser_on, tab_r0, tab_dr, tab_e1, tab_e2, k2)
            for i in range(N_Y):
                yt[i] = y[i] + 0.75 * h * k2[i]
            s1, s2 = _neck_targets(yt, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
            _rates(yt, lag_step(tn1, g1, s1, 0.75 * h, tau), lag_step(tn2, g2, s2, 0.75 * h, tau), p,
                   laser_on, tab_r0, tab_dr, tab_e1, tab_e2, k3)
            for i in range(N_Y):
                ynew[i] = y[i] + h * (2.0 / 9.0 * k1[i] + 1.0 / 3.0 * k2[i] + 4.0 / 9.0 * k3[i])
            s1, s2 = _neck_targets(ynew, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
            tn1_new = lag_step(tn1, g1, s1, h, tau)
            tn2_new = lag_step(tn2, g2, s2, h, tau)
            _rates(ynew, tn1_new, tn2_new, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2, k4)
            err = 0.0
            for i in range(3):
                e_i = h * abs(_E1 * k1[i] + _E2 * k2[i] + _E3 * k3[i] + _E4 * k4[i])
                err = scaled_error(err, e_i, y[i], ynew[i], 0.0 if i == 0 else t_init, scale[i], rtol)
            err = finite_error(err)
            steps += 1
            if err > 1.0:
                rejected += 1
                h = shrunk_step(h, err)
                if h < h_min:
                    return L.STATUS_STEP_UNDERFLOW
                continue
            t_new = t + h
            while j < n_out and t_out[j] <= t_new:
                sig = (t_out[j] - t) / h
                hermite_point(y, k1, ynew, k4, h, sig, yt)
                s1, s2 = _neck_targets(yt, p, laser_on, tab_r0, tab_dr, tab_e1, tab_e2)
                if not _write(j, yt, lag_step(tn1, g1, s1, sig * h, tau),
                              lag_step(tn2, g2, s2, sig * h, tau), p, neck, temp1, temp2, tneck,
                              delta_out, regime_out, ledger_out):
                    return 1
                j += 1
            for i in range(N_Y):
                y[i] = ynew[i]
                k1[i] = k4[i]
            if y[0] > HALF_PI:
                y[0] = HALF_PI  # the end state: one sphere
            tn1 = tn1_new
            tn2 = tn2_new
            t = t_new
            if not (math.isfinite(y[0]) and math.isfinite(y[1]) and math.isfinite(y[2])):
                return 1
            h = grown_step(h, err, 0.9)
    while j < n_out:  # rows at the very end (round-off in the last boundary)
        if not _write(j, y, tn1, tn2, p, neck, temp1, temp2, tneck, delta_out, regime_out, ledger_out):
            return 1
        j += 1
    stats[KSTAT_STEPS] = steps
    stats[KSTAT_REJECTED] = rejected
    return 0


@njit(cache=True)
def _allocate(n, k):
    """Output arrays of the kinetic kernel (NaN until written): neck, temp1, temp2, delta, tneck
    [n, k], regime [n, k] (int8), ledger [n, k, N_LEDGER], status [n] (int64)."""
    return (np.full((n, k), np.nan), np.full((n, k), np.nan), np.full((n, k), np.nan),
            np.full((n, k), np.nan), np.full((n, k), np.nan), np.zeros((n, k), dtype=np.int8),
            np.full((n, k, L.N_LEDGER), np.nan), np.zeros(n, dtype=np.int64))


@njit(parallel=True, cache=True, error_model="numpy")
def run_batch_kinetic(P, t_out, rtol, max_steps, tab_r0, tab_dr, tab_e1, tab_e2):
    """Integrate every row of the kinetic parameter matrix ``P[N, L.N_PARAMS + N_COLUMNS]`` (:mod:`.layout`, then this law's block).

    Returns ``neck``, ``temp1``, ``temp2``, ``delta`` (= R0 x^2, also the plastic overlap), ``regime``,
    ``ledger``, ``status`` as the other kernels, the neck temperature ``tneck[N, K]`` [K] and
    ``stats[N, N_KSTATS]`` (adaptive steps tried, rejected).
    """
    n = P.shape[0]
    k = t_out.shape[0]
    neck, temp1, temp2, delta, tneck, regime, ledger, status = _allocate(n, k)
    stats = np.zeros((n, N_KSTATS))
    for i in prange(n):
        status[i] = _run_one(P[i], t_out, rtol, max_steps, tab_r0, tab_dr, tab_e1, tab_e2, neck[i], temp1[i],
                             temp2[i], tneck[i], delta[i], regime[i], ledger[i], stats[i])
    return neck, temp1, temp2, delta, regime, ledger, status, tneck, stats


# ------------------------------------------------------------------------------------------------
# orchestration (plain Python)
# ------------------------------------------------------------------------------------------------

def neck_lag_time(lag_length_m, material: dict):
    """tau = l^2 / alpha [s] with the thermal diffusivity alpha = k / (rho c_p) of the material."""
    alpha = material["thermal_conductivity_W_mK"] / (material["density_kg_m3"] * material["heat_capacity_J_kgK"])
    return np.asarray(lag_length_m, dtype=float) ** 2 / alpha


def theta_of_neck_ratio(x0) -> np.ndarray:
    """Pokluda angle theta [rad] of neck ratios a/R0 in (0, 2^(1/3)) (inverse of Eq. 24)."""
    x0 = np.atleast_1d(np.asarray(x0, dtype=float))
    return np.array([pokluda_theta_of_neck(float(x), float(x)) for x in x0])


def check(v: dict, scene) -> None:
    """Refuse values the kinetic law cannot run (finiteness is checked for every law beforehand).

    Raises
    ------
    InputError
        For a material without a ``viscosity`` block, an unknown ``contact.neck_law`` or a
        non-physical value (naming the parameter).
    """
    where = f"case {scene.case_name!r}"
    material = scene.material
    if not material.get("viscosity"):
        raise InputError(f"{where}: contact law 'kinetic' needs a 'viscosity' block in material file "
                         f"{material.get('source_file', material['name'])!r}")
    for name in ("viscosity", "surface_tension", "viscosity_reference_temperature", "wlf_c2",
                 "separation_distance"):
        if np.any(v[name] <= 0):
            raise InputError(f"{where}: parameter {name!r} must be > 0, got {float(v[name][v[name] <= 0][0])!r}")
    for name in ("activation_energy", "wlf_c1", "neck_lag_length", "neck_heating", "convection", "emissivity",
                 "laser_gain"):
        if np.any(v[name] < 0):
            raise InputError(f"{where}: parameter {name!r} must be >= 0, got {float(v[name][v[name] < 0][0])!r}")
    x0 = v["initial_neck_ratio"]
    if np.any((x0 <= 0) | (x0 >= TWO_POW_ONE_THIRD)):
        bad = x0[(x0 <= 0) | (x0 >= TWO_POW_ONE_THIRD)][0]
        raise InputError(f"{where}: initial_neck_ratio must lie in (0, 2^(1/3)) for the kinetic law, got {float(bad)!r}")
    if scene.neck_law not in NECK_LAWS:
        raise InputError(f"{where}: contact.neck_law {scene.neck_law!r}; known: {', '.join(NECK_LAWS)}")


def pack(P: np.ndarray, v: dict, scene) -> None:
    """Fill the kinetic law's own columns of ``P`` (the shared ones are filled already)."""
    P[:, THETA0] = theta_of_neck_ratio(v["initial_neck_ratio"])
    P[:, VISCOSITY_LAW] = VISCOSITY_LAWS[scene.material["viscosity"]["law"]]
    P[:, VISCOSITY] = v["viscosity"]
    P[:, T_VISCOSITY] = v["viscosity_reference_temperature"]
    P[:, ACTIVATION] = v["activation_energy"]
    P[:, WLF_C1] = v["wlf_c1"]
    P[:, WLF_C2] = v["wlf_c2"]
    P[:, NECK_LAG_TIME] = neck_lag_time(v["neck_lag_length"], scene.material)
    P[:, NECK_HEATING] = v["neck_heating"]
    if scene.neck_law == "staged":
        # the paper's stage 2 up to its crossing with the viscous stage (model.md section 3); kept
        # below the end state, where Pokluda's dx/dtheta vanishes
        ratio = v["separation_distance"] / scene.radius
        P[:, X_VISC] = np.minimum(PAPER_VISC_PREFACTOR * ratio ** 0.4, STAGED_X_MAX)
        P[:, VE_FACTOR] = (63.0 * PI ** 3 / 64.0) * ratio ** 2


def run(scene, P: np.ndarray, fidelity: str = "quasistatic") -> SimulationResult:
    """Run the rows of the parameter matrix ``P`` with the kinetic law; see :func:`sintercal.engine.simulate`.

    The model has no inertia: ``fidelity`` is ``quasistatic`` whatever the case asks for. Returns a
    :class:`~sintercal.engine.result.SimulationResult` with ``qs_steps`` the adaptive steps and
    ``neck_temperature_K[N, K]``.
    """
    qs = scene.quasistatic
    r0, dr, e1, e2 = scene.absorption
    times = scene.times_s
    res = run_batch_kinetic(P, times, float(qs["rtol"]), int(qs["max_steps"]),
                            float(r0), float(dr), np.ascontiguousarray(e1, dtype=float),
                            np.ascontiguousarray(e2, dtype=float))
    neck, t1, t2, delta, regime, ledger, status, tneck, stats = res
    failed = np.flatnonzero(status)
    if failed.size:
        log.warning("case %s: %d of %d kinetic samples failed (first: sample %d, status %d); their rows are NaN",
                    scene.case_name, failed.size, len(P), failed[0], status[failed[0]])
        for arr in (neck, t1, t2, delta, tneck, ledger):
            arr[failed] = np.nan
    nn = len(P)
    return SimulationResult(
        times_s=times, neck_ratio=neck, temperature_K=np.stack([t1, t2], axis=1), overlap_m=delta,
        plastic_overlap_m=delta.copy(), regime=regime, ledger_J=ledger, status=status, dt=scene.dt,
        n_steps=scene.n_steps, law="kinetic", fidelity="quasistatic", handover_s=np.zeros(nn),
        lag=np.full(nn, np.nan), qs_steps=stats[:, KSTAT_STEPS].astype(np.int64), neck_temperature_K=tneck)


def warm(scene, P: np.ndarray, group: str = "kinetic") -> None:
    """Compile (or load) the kinetic kernel: one run of ``P`` (its only group, ``kinetic``)."""
    run(scene, P)
