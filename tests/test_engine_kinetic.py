"""The kinetic pair model (docs/engine.md, "Kinetic pair model"): analytic limits and bookkeeping."""

import math
from dataclasses import replace

import numpy as np
import pytest

from sintercal.config import load_case
from sintercal.engine import absorbed_over_irradiated, build_scene, simulate
from sintercal.engine.heat import lag_step, relaxation_factor
from sintercal.engine.kinetic import neck_lag_time
from sintercal.engine.layout import REGIME_CAP, REGIME_VISCOELASTIC, REGIME_VISCOUS
from sintercal.engine.viscosity import arrhenius_viscosity, wlf_viscosity
from sintercal.problem import scenes, simulate_samples, space_from_case

CONSTANT_ABSORPTION = (0.0, 1.0, np.full(2, 0.3), np.full(2, 0.3))


@pytest.fixture(scope="module")
def pa12(repo_root):
    return load_case(repo_root / "config/cases/pa12_e192_kinetic.yaml")


@pytest.fixture(scope="module")
def ps_joint(repo_root):
    return load_case(repo_root / "config/cases/ps_joint_kinetic.yaml")


def _isothermal(case, x0, end_time_s, time_step_s, rtol=1e-9):
    """The case without heat or laser, at its chamber temperature, starting from neck ratio x0."""
    return build_scene(case.with_changes({
        "scene.heat": False, "scene.laser": None, "scene.end_time_s": end_time_s,
        "integration.time_step_s": time_step_s, "integration.output": {"mode": "uniform", "n_times": 201},
        "integration.quasistatic": {"rtol": rtol, "max_steps": 200000, "max_lag": 3e-4},
        "fixed.initial_neck_ratio": x0, "experiments": []}))


def test_frenkel_limit_theta_squared_is_gamma_t_over_eta_r(pa12):
    """Small angles: theta^2 - theta_0^2 = gamma t / (eta R0) (Pokluda's small-angle limit, Eq. 22 with
    C1 = 1/(8 eta)); a/R0 = theta (1 + O(theta^2)), so at a/R0 <= 0.01 the ratio is 1 to ~1e-4."""
    scene = _isothermal(pa12, 1e-3, 1.0, 1e-3)
    eta, gamma, r0 = 2.5e6, scene.material["surface_tension_N_m"], scene.radius
    t_ref = scene.chamber_temperature_K  # Arrhenius at its own reference temperature: eta exactly
    res = simulate(scene, {"viscosity": eta, "viscosity_reference_temperature": t_ref})
    x = res.neck_ratio[0]
    t = res.times_s
    assert x[-1] < 0.011  # still in the small-angle regime
    ratio = (x[1:] ** 2 - x[0] ** 2) / (gamma * t[1:] / (eta * r0))
    np.testing.assert_allclose(ratio, 1.0, rtol=2e-4)
    assert np.all(res.regime[0] == REGIME_VISCOUS)
    # the classical Frenkel 3/2 prefactor is *not* what this law integrates
    assert abs(ratio[-1] - 1.5) > 0.4


def test_pokluda_end_state_is_one_sphere(pa12):
    """theta -> pi/2: a/R0 -> 2^(1/3) (volume of two spheres in one), monotone, never beyond."""
    scene = _isothermal(pa12, 0.14, 200.0, 1e-2)
    t_ref = scene.chamber_temperature_K
    res = simulate(scene, {"viscosity": 30.0, "viscosity_reference_temperature": t_ref})
    x = res.neck_ratio[0]
    assert np.all(np.diff(x) >= -1e-12)
    assert x.max() <= 2.0 ** (1.0 / 3.0) + 1e-12
    assert x[-1] == pytest.approx(2.0 ** (1.0 / 3.0), abs=1e-6)
    assert res.regime[0, -1] in (REGIME_VISCOUS, REGIME_CAP)


def test_staged_law_grows_x7_linearly_then_switches_to_pokluda(pa12):
    """neck_law staged, isothermal: x^7 - x0^7 = (63 pi^3/64) (delta_c/R0)^2 gamma t / (eta R0) (the
    paper's stage 2 with C1 = 1/(8 eta)) below x_v = (63 pi^3/64)^(1/5) (delta_c/R0)^(2/5), where the
    law hands over to the viscous stage."""
    scene = _isothermal(pa12.with_changes({"contact.neck_law": "staged"}), 0.05, 4.0, 1e-3)
    eta, gamma, r0 = 2.5e3, scene.material["surface_tension_N_m"], scene.radius
    delta_c = 1e-3 * r0
    x_v = (63 * math.pi**3 / 64) ** 0.2 * 1e-3 ** 0.4
    res = simulate(scene, {"viscosity": eta, "viscosity_reference_temperature": scene.chamber_temperature_K,
                           "separation_distance": delta_c})
    x, t, regime = res.neck_ratio[0], res.times_s, res.regime[0]
    stage2 = x < x_v
    assert stage2[0] and not stage2[-1]  # both stages are on the record
    expect = 63 * math.pi**3 / 64 * 1e-6 * gamma * t[stage2] / (eta * r0)
    np.testing.assert_allclose(x[stage2] ** 7 - 0.05**7, expect, rtol=1e-4)
    assert np.all(regime[stage2] == REGIME_VISCOELASTIC) and np.all(regime[~stage2] == REGIME_VISCOUS)
    assert np.all(np.diff(x) > 0)
    # the default law is Pokluda's from the start
    res_p = simulate(_isothermal(pa12, 0.05, 4.0, 1e-3), {"viscosity": eta,
                                                         "viscosity_reference_temperature": scene.chamber_temperature_K})
    assert np.all(res_p.regime[0] == REGIME_VISCOUS)


def test_heated_neck_zone_sits_h_times_the_absorbed_power_above_the_particle(pa12):
    """neck_heating H, no lag: during the pulse each neck zone is at T_i + H (E_in/t_L) e_i, the beam
    power the particle absorbs (without the bulk's laser_gain); after the pulse it is at T_i again.
    With a lag the excess follows the step response 1 - e^(-t/tau)."""
    values = {"convection": 0.0, "pulse_start": 0.0, "laser_gain": 2.0, "viscosity": 1e9, "neck_heating": 1e5}
    scene = _step_scene(pa12, 0.0, n_times=2001)  # rows every 0.25 ms: three inside the pulse
    res = simulate(scene, values)
    t = res.times_s
    power = scene.laser_energy_J / scene.pulse_duration_s * 0.3  # the beam's share per particle [W]
    excess = res.neck_temperature_K[0] - res.temperature_K[0].mean(axis=0)
    during, after = (t > 0) & (t < scene.pulse_duration_s), t > scene.pulse_duration_s
    assert during.sum() == 3 and after.sum() > 10
    np.testing.assert_allclose(excess[during], 1e5 * power, rtol=1e-9)
    np.testing.assert_allclose(excess[after], 0.0, atol=1e-9)
    # the zone's excess does not pass through laser_gain: a pulse the bulk does not absorb
    # (gain 0) leaves the particles at the chamber temperature and still heats the zone by H P
    dark = simulate(scene, {**values, "laser_gain": 0.0})
    np.testing.assert_allclose(dark.temperature_K[0], scene.chamber_temperature_K, rtol=0, atol=1e-9)
    dark_excess = dark.neck_temperature_K[0] - dark.temperature_K[0].mean(axis=0)
    np.testing.assert_allclose(dark_excess[during], 1e5 * power, rtol=1e-9)
    # a lagged zone: the excess after a 1 ms pulse has risen to H P (1 - e^(-t_L/tau)) and decays
    lag_length = 2e-5
    tau = float(neck_lag_time(lag_length, scene.material))
    lagged = simulate(_step_scene(pa12, lag_length, n_times=2001), values)
    plain = simulate(_step_scene(pa12, lag_length, n_times=2001), {**values, "neck_heating": 0.0})
    extra = lagged.neck_temperature_K[0] - plain.neck_temperature_K[0]
    t_l = scene.pulse_duration_s
    np.testing.assert_allclose(extra[after], 1e5 * power * (1 - math.exp(-t_l / tau)) * np.exp(-(t[after] - t_l) / tau),
                               rtol=1e-6, atol=1e-6)
    # the zone changes the neck only: the particles' temperatures are those without it
    np.testing.assert_allclose(lagged.temperature_K, plain.temperature_K, rtol=1e-12)


def test_arrhenius_against_hand_values():
    # 270 exp[(5e4 / 8.314462618)(1/473.15 - 1/453.15)] = 270 exp(-0.560980) = 154.0798 Pa s
    assert arrhenius_viscosity(473.15, 270.0, 453.15, 5.0e4) == pytest.approx(154.0798357, rel=1e-8)
    # cooler than T_ref: 270 exp(+0.776961) = 585.9932 Pa s
    assert arrhenius_viscosity(428.15, 270.0, 453.15, 5.0e4) == pytest.approx(585.9931518, rel=1e-8)
    assert arrhenius_viscosity(453.15, 270.0, 453.15, 5.0e4) == pytest.approx(270.0, rel=1e-14)


def test_wlf_against_hand_values():
    # T_g + 10 K: log10(eta/eta_g) = -17.44 * 10 / 61.6 = -2.8311688 -> 1.475133e9 Pa s
    assert wlf_viscosity(383.15, 1e12, 373.15, 17.44, 51.6) == pytest.approx(1.4751329666e9, rel=1e-8)
    # T_g + 50 K: -17.44 * 50 / 101.6 = -8.5826772 -> 2614.104 Pa s
    assert wlf_viscosity(423.15, 1e12, 373.15, 17.44, 51.6) == pytest.approx(2614.1038375, rel=1e-8)
    assert wlf_viscosity(373.15, 1e12, 373.15, 17.44, 51.6) == pytest.approx(1e12, rel=1e-14)
    # far below T_g the glass does not flow: held at eta_g 10^C1, finite and monotone
    frozen = wlf_viscosity(273.15, 1e12, 373.15, 17.44, 51.6)
    assert frozen == pytest.approx(1e12 * 10 ** 17.44, rel=1e-8)
    assert wlf_viscosity(360.0, 1e12, 373.15, 17.44, 51.6) < frozen
    # beyond T_g + 100 K: Arrhenius with WLF's value and slope there, B = ln10 C1 C2 T*^2/(C2 + 100)^2
    # = ln10 * 17.44 * 51.6 * 473.15^2 / 151.6^2 = 20184.18 K; at T_g + 120 K:
    # eta = 1e12 10^(-11.50396) exp[20184.18 (1/493.15 - 1/473.15)] = 3.13359 * 0.177272 = 0.555499 Pa s
    assert wlf_viscosity(493.15, 1e12, 373.15, 17.44, 51.6) == pytest.approx(0.5554987, rel=1e-6)
    for dt in (1e-6, -1e-6):  # continuous across T*
        assert wlf_viscosity(473.15 + dt, 1e12, 373.15, 17.44, 51.6) == pytest.approx(
            1e12 * 10 ** (-17.44 * 100 / 151.6), rel=1e-6)


def test_lag_step_is_exact_for_a_linear_drive():
    tau, h = 0.02, 0.013
    # constant drive: Tn = T + (Tn0 - T) e^(-h/tau)
    assert lag_step(300.0, 350.0, 350.0, h, tau) == pytest.approx(350.0 - 50.0 * math.exp(-h / tau), rel=1e-14)
    # linear drive T = T0 + m s: Tn(h) = T1 - m tau + (Tn0 - T0 + m tau) e^(-h/tau)
    m = 400.0
    expect = 300.0 + m * h - m * tau + (290.0 - 300.0 + m * tau) * math.exp(-h / tau)
    assert lag_step(290.0, 300.0, 300.0 + m * h, h, tau) == pytest.approx(expect, rel=1e-13)
    assert lag_step(290.0, 300.0, 310.0, h, 0.0) == 310.0  # tau = 0: no lag


def _step_scene(case, lag_length, n_times=101):
    """Laser heating without losses: a linear temperature ramp over the 1 ms pulse, then constant."""
    c = case.with_changes({
        "scene.end_time_s": 0.5, "integration.quasistatic": {"rtol": 1e-8, "max_steps": 200000, "max_lag": 3e-4},
        "integration.output": {"mode": "uniform", "n_times": n_times},
        "fixed.emissivity": 0.0, "fixed.neck_lag_length": lag_length, "experiments": []})
    c = replace(c, parameters=tuple(p for p in c.parameters if p.name != "neck_lag_length"))
    return build_scene(c, absorption=CONSTANT_ABSORPTION)


def test_neck_temperature_step_response(pa12):
    """After the pulse (a 1 ms ramp of height dT) the neck lags with exp(-(t - t_L)/tau), tau = l^2/alpha,
    starting from the ramp's deficit dT phi(t_L/tau), phi(z) = (1 - e^-z)/z."""
    lag_length = 1.0e-4
    scene = _step_scene(pa12, lag_length)
    values = {"convection": 0.0, "pulse_start": 0.0, "laser_gain": 2.0, "viscosity": 1e9}
    res = simulate(scene, values)
    tau = float(neck_lag_time(lag_length, scene.material))
    assert tau == pytest.approx(lag_length**2 / (0.240 / (1020.0 * 1200.0)), rel=1e-12)
    t = res.times_s
    tp = res.temperature_K[0].mean(axis=0)
    jump = 2.0 * scene.laser_energy_J * 0.6 / (2.0 * scene.mass * 1200.0)  # absorbed / (2 m c_p)
    after = t > 1e-3
    np.testing.assert_allclose(tp[after] - scene.chamber_temperature_K, jump, rtol=1e-9)
    t_l = 1e-3
    deficit = jump * relaxation_factor(t_l / tau) * np.exp(-(t[after] - t_l) / tau)
    np.testing.assert_allclose(tp[after] - res.neck_temperature_K[0, after], deficit, rtol=1e-6, atol=1e-9)
    # no lag: the neck is at the particle temperature
    res0 = simulate(_step_scene(pa12, 0.0), values)
    np.testing.assert_array_equal(res0.neck_temperature_K[0], res0.temperature_K[0].mean(axis=0))


def test_energy_ledger_closes_and_absorbed_over_irradiated(pa12):
    scene = build_scene(pa12, absorption=CONSTANT_ABSORPTION)
    rng = np.random.default_rng(7)
    n = 6
    values = {"laser_gain": rng.uniform(1, 10, n), "convection": rng.uniform(285, 1200, n),
              "neck_lag_length": rng.uniform(1e-6, 1e-4, n), "pulse_start": rng.uniform(0, 1e-3, n)}
    res = simulate(scene, values)
    assert np.all(res.status == 0)
    absorbed = res.ledger_J[..., 0]
    assert np.all(absorbed[:, -1] > 0)
    assert np.max(np.abs(res.ledger_residual_J) / absorbed[:, -1:]) < 1e-12
    # the whole pulse lies inside the run: absorbed = gain (e1 + e2) E_in exactly
    np.testing.assert_allclose(absorbed_over_irradiated(res, scene.laser_energy_J), values["laser_gain"] * 0.6,
                               rtol=1e-12)
    assert np.all(absorbed_over_irradiated(res, 0.0) != absorbed_over_irradiated(res, 0.0))  # NaN without laser


def test_joint_case_shares_parameters_in_one_column(ps_joint):
    # no radiation, no expansion, one output grid: the heat balance is then linear in E_in
    ps_joint = ps_joint.with_changes({"fixed.emissivity": 0.0, "material.thermal_expansion_1_K": 0.0,
                                      "integration.output": {"mode": "uniform", "n_times": 251},
                                      "integration.quasistatic.rtol": 1e-9})
    names = space_from_case(ps_joint).names
    assert len(names) == len(set(names)) <= 6
    assert all(not p.experiments for p in ps_joint.parameters)
    samples = np.array([[3e8, 60.0, 478.0, 0.0, 1e6], [3e8, 80.0, 478.0, 5e-6, 1e7]])
    assert samples.shape[1] == len(names)
    sc = scenes(ps_joint, absorption=CONSTANT_ABSORPTION)
    runs = simulate_samples(ps_joint, samples, sc)
    assert sorted(runs) == [f"ps_e{e}" for e in (19, 21, 23, 25, 27)]
    # one column drives every experiment: with the same parameters the rise scales with E_in
    peak = {name: run["temperature_K"].max(axis=(1, 2)) for name, run in runs.items()}
    rise = {name: peak[name] - sc[name].chamber_temperature_K for name in peak}
    for name in runs:
        assert np.all(runs[name]["status"] == 0)
        np.testing.assert_allclose(rise[name] / rise["ps_e19"], sc[name].laser_energy_J / 19e-6, rtol=1e-7)


KINETIC_CASES = ("pa12_e192_kinetic", "ps_joint_kinetic", "ps_e19_kinetic", "ps_e21_kinetic", "ps_e23_kinetic",
                 "ps_e25_kinetic", "ps_e27_kinetic")


@pytest.mark.parametrize("name", KINETIC_CASES)
def test_kinetic_cases_load_and_run(repo_root, name):
    case = load_case(repo_root / f"config/cases/{name}.yaml")
    assert case.contact.law == "kinetic"
    assert len(case.parameters) <= 6 and all(not p.experiments for p in case.parameters)
    floor = {"pa12": 285.0, "ps": 478.0}[case.material["name"]]  # h >= Nu = 2 gas conduction
    assert [p.lower for p in case.parameters if p.name == "convection"] == [floor]
    assert case.fixed["emissivity"] == 0.9
    for exp_scene in scenes(case, absorption=CONSTANT_ABSORPTION).values():
        res = simulate(exp_scene, n=2)
        assert res.law == "kinetic" and np.all(res.status == 0)
        expected = (REGIME_VISCOELASTIC,) if case.contact.neck_law == "staged" else (REGIME_VISCOUS, REGIME_CAP)
        assert np.all(np.isin(res.regime, expected))


def test_kinetic_law_refuses_bad_input(pa12):
    from sintercal.errors import InputError

    c = pa12.with_changes({"material.viscosity": None})
    with pytest.raises(InputError, match="needs a 'viscosity' block in material file"):
        simulate(build_scene(c, absorption=CONSTANT_ABSORPTION))
    scene = build_scene(pa12, absorption=CONSTANT_ABSORPTION)
    with pytest.raises(InputError, match="'viscosity' must be > 0"):
        simulate(scene, {"viscosity": -1.0})
    with pytest.raises(InputError, match="initial_neck_ratio must lie in"):
        simulate(scene, {"initial_neck_ratio": 0.0})
