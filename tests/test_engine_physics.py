"""Engine physics: the paper law's analytic limits, heat transfer, energy ledger, convergence, stability."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sintercal.config import load_case
from sintercal.engine import build_scene, simulate
from sintercal.engine.contact import paper_sinter_rate, pokluda_neck, pokluda_theta_of_neck, pokluda_theta_rate
from sintercal.engine.heat import STEFAN_BOLTZMANN
from sintercal.engine.layout import REGIME_ADHESIVE, REGIME_VISCOELASTIC
from sintercal.errors import InputError

CONSTANT_ABSORPTION = (0.0, 1.0, np.full(2, 0.45), np.full(2, 0.45))


@pytest.fixture(scope="module")
def cases(repo_root):
    names = ["pa12_isothermal", "pa12_e192", "ps_e19", "ps_e21", "ps_e23", "ps_e25", "ps_e27"]
    return {n: load_case(repo_root / f"config/cases/{n}.yaml") for n in names}


def variant(case, **changes):
    """A loaded case with dotted-path changes, e.g. ``**{"scene.end_time_s": 1.0}``."""
    return case.with_changes(changes)


# ---------------------------------------------------------------------------------------------
# paper law: Frenkel-Pokluda (Eq. 21 corrected, 22, 24), JKR plateau, Eq. 12
# ---------------------------------------------------------------------------------------------

def test_pokluda_small_angle_limit_is_eq22():
    k_rate = 8 * 0.034 * 0.01 / 125e-6
    for theta in (1e-4, 1e-3):  # rate: theta * dtheta/dt -> K/2
        assert theta * pokluda_theta_rate(theta, k_rate) / (0.5 * k_rate) == pytest.approx(1.0, rel=1e-6)
    # integrated from near 0: theta^2 = 8 gamma C1 t / R0 (Eq. 22)
    t0 = 1e-8 / k_rate
    sol = solve_ivp(lambda t, y: [pokluda_theta_rate(y[0], k_rate)], (t0, 1e-3 / k_rate), [1e-4],
                    rtol=1e-12, atol=1e-16, dense_output=True)
    for t in np.geomspace(1e-6, 1e-3, 4) / k_rate:
        assert sol.sol(t)[0] ** 2 / (k_rate * t) == pytest.approx(1.0, rel=1e-3)


def test_pokluda_full_coalescence_limit():
    x, _ = pokluda_neck(0.5 * math.pi)
    assert x == pytest.approx(2 ** (1 / 3), rel=1e-12)  # Eq. 24 at theta = pi/2
    assert pokluda_theta_rate(0.5 * math.pi - 1e-9, 1.0) < 1e-8  # growth stops there
    for theta in (0.01, 0.3, 1.0, 1.5):
        assert pokluda_theta_of_neck(pokluda_neck(theta)[0], 0.1) == pytest.approx(theta, rel=1e-12)


def test_paper_law_no_growth_below_jkr(cases):
    # a relaxed neck at a/R = 0.01, below the JKR ratio 0.0222, with a weak adhesive pull
    case = variant(cases["pa12_isothermal"], **{"contact.law": "paper", "scene.end_time_s": 1.0,
                                                 "integration.output.mode": "uniform",
                                                 "scene.initial_state": "equilibrium",
                                                 "fixed.initial_neck_ratio": 0.01,
                                                 "fixed.sinter_adhesion_ratio": 1e-6})
    scene = build_scene(case)
    x_jkr = (9 * math.pi * 3.0303030303030305e-10 * 0.041 / 32.1e-6) ** (1 / 3)
    assert paper_sinter_rate(32.1e-6 * (0.99 * x_jkr) ** 2, 32.1e-6, x_jkr, 0.1, 1.0, 1.0, 0.0)[0] == 0.0
    res = simulate(scene, {"fluidity": 10.0, "separation_distance": 1e-6})
    assert np.all(res.regime[0] == REGIME_ADHESIVE)
    assert res.neck_ratio[0].max() < x_jkr
    assert np.ptp(res.neck_ratio[0]) < 1e-6


@pytest.mark.parametrize("fidelity", ["dynamic", "quasistatic"])
def test_paper_law_viscoelastic_stage_follows_eq12(cases, fidelity):
    """x^7 - x0^7 = (63 pi^3/16) (delta_c/R)^2 (2 C1 gamma t / R): Eq. 12 started from x0."""
    # delta_c = 1 um puts the stage-3 switch at x_v = 0.50 and a tiny C1 keeps the growth slow;
    # a weak pull keeps the elastic part of the overlap negligible (x measures delta_p)
    radius, gamma, c1, delta_c = 32.1e-6, 0.041, 3e-7, 1e-6
    case = variant(cases["pa12_isothermal"], **{"contact.law": "paper", "scene.end_time_s": 20.0,
                                                 "integration.output.mode": "uniform",
                                                 "fixed.initial_neck_ratio": 0.05,
                                                 "fixed.sinter_adhesion_ratio": 1e-6,
                                                 "scene.initial_state": "equilibrium"})
    res = simulate(build_scene(case), {"fluidity": c1, "separation_distance": delta_c}, fidelity=fidelity)
    t, x = res.times_s, res.neck_ratio[0]
    window = (t >= 2.0) & (t <= 20.0)  # a decade of time
    assert np.all(res.regime[0, window] == REGIME_VISCOELASTIC)
    x0 = x[0]
    expected = (x0**7 + 63 * math.pi**3 / 16 * (delta_c / radius) ** 2 * 2 * c1 * gamma * t / radius) ** (1 / 7)
    np.testing.assert_allclose(x[window], expected[window], rtol=1e-3)
    # and the log-log slope approaches 1/7 once x >> x0
    slope = np.polyfit(np.log(t[window]), np.log(x[window] ** 7 - x0**7), 1)[0] / 7
    assert slope == pytest.approx(1 / 7, rel=2e-3)


# ---------------------------------------------------------------------------------------------
# heat: Newton cooling, radiation in kelvin, energy ledger
# ---------------------------------------------------------------------------------------------

def _isolated(cases, h, eps, end=0.5, fidelity="dynamic"):
    """Two separated PA12 particles (no contact) heated by the pulse, then cooling freely."""
    case = variant(cases["pa12_e192"], **{"fixed.initial_neck_ratio": 0.0, "fixed.sinter_adhesion_ratio": 1e-3,
                                          "scene.end_time_s": end, "integration.output.mode": "uniform",
                                          "contact.softening": False, "material.thermal_expansion_1_K": 0.0})
    scene = build_scene(case, absorption=CONSTANT_ABSORPTION)
    res = simulate(scene, {"convection": h, "emissivity": eps, "laser_gain": 5.0, "pulse_start": 0.0},
                   fidelity=fidelity)
    return scene, res


def test_newton_cooling_matches_exponential(cases):
    h = 500.0
    scene, res = _isolated(cases, h, 0.0)
    assert np.all(res.overlap_m <= 0)
    tau = scene.mass * scene.material["heat_capacity_J_kgK"] / (h * 4 * math.pi * scene.radius**2)
    t = res.times_s
    after = t >= 2e-3
    T = res.temperature_K[0, 0]
    t_f = scene.chamber_temperature_K
    i0 = np.flatnonzero(after)[0]
    expected = t_f + (T[i0] - t_f) * np.exp(-(t[after] - t[i0]) / tau)
    np.testing.assert_allclose(T[after] - t_f, expected - t_f, rtol=1e-6)


def test_radiation_uses_kelvin(cases):
    scene, res = _isolated(cases, 0.0, 1.0)
    area = 4 * math.pi * scene.radius**2
    mcp = scene.mass * scene.material["heat_capacity_J_kgK"]
    t_env = scene.chamber_temperature_K
    t, T = res.times_s, res.temperature_K[0, 0]
    i0 = np.flatnonzero(t >= 2e-3)[0]

    def cooling(kelvin_offset):
        def rhs(_, y):
            temp, env = y[0] - kelvin_offset, t_env - kelvin_offset
            return [STEFAN_BOLTZMANN * area * (env**4 - temp**4) / mcp]
        return solve_ivp(rhs, (t[i0], t[-1]), [T[i0]], t_eval=t[i0:], rtol=1e-12, atol=1e-12).y[0]

    np.testing.assert_allclose(T[i0:] - t_env, cooling(0.0) - t_env, rtol=2e-4)
    celsius = cooling(273.15)  # the same law evaluated in degC cools far more slowly
    assert abs((celsius[-1] - t_env) / (T[-1] - t_env) - 1) > 0.1


@pytest.mark.parametrize("fidelity", ["dynamic", "quasistatic", "auto"])
@pytest.mark.parametrize("name", ["pa12_e192", "ps_e23"])
def test_energy_ledger_closes(cases, name, fidelity):
    scene = build_scene(cases[name], absorption=CONSTANT_ABSORPTION)
    rng = np.random.default_rng(0)
    box = {p.model: (p.lower, p.upper) for p in cases[name].parameters}
    values = {k: rng.uniform(lo, hi, 6) for k, (lo, hi) in box.items()}
    res = simulate(scene, values, fidelity=fidelity)
    assert np.all(res.status == 0)
    absorbed = res.ledger_J[:, -1, 0]
    expected = values["laser_gain"] * scene.laser_energy_J * 0.9  # 2 x 0.45, pulse fully inside the run
    np.testing.assert_allclose(absorbed, expected, rtol=1e-12)
    assert np.max(np.abs(res.ledger_residual_J) / absorbed[:, None]) < 1e-9


# ---------------------------------------------------------------------------------------------
# convergence in dt (the stable delta_p update) and stability limits
# ---------------------------------------------------------------------------------------------

def _corners(case, n=10, seed=1):
    """Parameter sets spanning the case's box: its extreme corners of C1 and k1 plus random points."""
    pars = case.parameters
    rng = np.random.default_rng(seed)
    unit = rng.uniform(size=(n, len(pars)))
    names = [p.model for p in pars]
    for row, (c1, k1) in enumerate([(1, 1), (1, 0), (0, 1), (0, 0)]):
        unit[row, names.index("fluidity")] = c1
        unit[row, names.index("stiffness")] = k1
    values = {}
    for j, p in enumerate(pars):
        lo, hi = p.lower, p.upper
        u = np.clip(unit[:, j], 1e-9, 1 - 1e-9)
        values[p.model] = np.exp(np.log(lo) + u * np.log(hi / lo)) if p.scale == "log" else lo + u * (hi - lo)
    return values


@pytest.mark.parametrize("name", ["pa12_e192", "ps_e19", "ps_e21", "ps_e23", "ps_e25", "ps_e27"])
def test_halving_dt_changes_neck_by_less_than_1e3(cases, name):
    scene = build_scene(cases[name], absorption=CONSTANT_ABSORPTION)
    values = _corners(cases[name])
    coarse = simulate(scene, values, fidelity="dynamic")
    fine = simulate(scene, values, dt=scene.dt / 2, fidelity="dynamic")
    np.testing.assert_allclose(fine.times_s, coarse.times_s, atol=scene.dt)
    assert np.all(coarse.status == 0) and np.all(fine.status == 0)
    # at the experiment's own points, where the fit is measured (past E27's last neck point a fully
    # coalesced pair rings after the plastic cap; that part of the curve is never compared with data)
    data = cases[name].experiments[0].data

    def at(res, observable):
        times = data[observable][0]
        curves = res.neck_ratio if observable == "neck_ratio" else res.temperature_K.mean(axis=1)
        return np.array([np.interp(times, res.times_s, c) for c in curves])

    err = np.abs(at(fine, "neck_ratio") - at(coarse, "neck_ratio")).max(axis=1)
    assert err.max() < 1e-3, f"max |d a/R| per sample: {np.round(err, 5)}"
    assert np.abs(at(fine, "temperature") - at(coarse, "temperature")).max() < 0.5
    if name != "ps_e27":  # no coalescence inside these boxes: the whole curve converges too
        assert np.abs(fine.neck_ratio - coarse.neck_ratio).max() < 1e-3


def test_explicit_update_is_not_converged_where_stable_one_is(cases):
    """The motivation for the stable update: MercuryDPM's explicit delta_p at large C1 (docs/model.md section 6)."""
    scene = build_scene(cases["ps_e27"], absorption=CONSTANT_ABSORPTION)
    values = _corners(cases["ps_e27"], n=4)
    explicit = simulate(scene, values, law="mercurydpm")
    explicit_fine = simulate(scene, values, law="mercurydpm", dt=scene.dt / 4)
    assert np.abs(explicit.neck_ratio - explicit_fine.neck_ratio).max() > 1e-2


def test_time_step_above_the_explicit_limit_is_refused(cases):
    case = variant(cases["ps_e19"], **{"integration.time_step_s": 5e-3})
    scene = build_scene(case, absorption=CONSTANT_ABSORPTION)
    with pytest.raises(InputError, match="stability limit"):
        simulate(scene, {"stiffness": 3e-3})


@pytest.mark.parametrize("values, match", [
    ({"stiffness": -1.0}, "stiffness"),
    ({"restitution": 0.0}, "restitution"),
    ({"restitution": 1.5}, "restitution"),
    ({"fluidity": np.nan}, "fluidity"),
    ({"initial_neck_ratio": 1.2}, "initial_neck_ratio"),
    ({"no_such_parameter": 1.0}, "no_such_parameter"),
])
def test_unphysical_inputs_are_refused(cases, values, match):
    scene = build_scene(cases["ps_e19"], absorption=CONSTANT_ABSORPTION)
    with pytest.raises(InputError, match=match):
        simulate(scene, values)


@pytest.mark.parametrize("name", ["pa12_e192", "ps_e19", "ps_e27"])
def test_output_steps_bracket_every_measured_time(cases, name):
    scene = build_scene(cases[name], absorption=CONSTANT_ABSORPTION)
    t = scene.times_s
    for times, _ in cases[name].experiments[0].data.values():
        k = np.searchsorted(t, times)  # first output at or after each measured time
        assert np.all(k < len(t)), "a measured time lies beyond the last output"
        assert np.all(t[k] - times < scene.dt * (1 + 1e-12))
        before = np.maximum(k - 1, 0)
        on_step = np.abs(t[k] - times) <= 1e-12 * np.maximum(times, 1.0)
        assert np.all(on_step | (times - t[before] < scene.dt * (1 + 1e-12)))


def test_pair_whose_centres_cross_is_failed_not_returned(cases):
    """Far outside the box (C1 = 3e4, 1e5) the pair runs through itself: status 4 and NaN rows, never a
    finite a/R of a pair that no longer exists nor an exception from inside the kernel."""
    for name in ("ps_e23", "ps_e19"):
        scene = build_scene(cases[name], absorption=CONSTANT_ABSORPTION)
        for fidelity in ("dynamic", "auto"):
            res = simulate(scene, {"fluidity": [3e4, 1e5, 1.0], "stiffness": 1e-4, "surface_tension": 0.06},
                           fidelity=fidelity)
            assert res.status.tolist() == [4, 4, 0], (name, fidelity, res.status)
            assert np.all(np.isnan(res.neck_ratio[:2])) and np.all(np.isfinite(res.neck_ratio[2]))
