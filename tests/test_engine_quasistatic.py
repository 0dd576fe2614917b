"""The quasi-static (overdamped) pair and the fidelity choice (docs/engine.md, "Fidelity").

Reference for agreement: the dynamic model at a quarter of the case's time step (converged: halving
dt moves a/R by < 1e-3, tests/test_engine_physics.py). The acceptance bound is |delta a/R| <= 2e-3
and |delta T| <= 1 K over the whole curve wherever the validity criterion allows the model.
"""

import logging
import math

import numpy as np
import pytest

from sintercal.config import load_case
from sintercal.engine import build_scene, simulate
from sintercal.engine.layout import REGIME_CAP, REGIME_VISCOELASTIC, ROW_REGIME

CONSTANT_ABSORPTION = (0.0, 1.0, np.full(2, 0.45), np.full(2, 0.45))


@pytest.fixture(scope="module")
def cases(repo_root):
    return {n: load_case(repo_root / f"config/cases/{n}.yaml") for n in ("pa12_e192", "ps_e23", "pa12_isothermal")}


def _box_samples(case, n, seed):
    """Log-uniform C1 and k1 over the case's box, every other parameter uniform in its box."""
    rng = np.random.default_rng(seed)
    out = {}
    for p in case.parameters:
        lo, hi = p.lower, p.upper
        u = rng.uniform(size=n)
        out[p.model] = lo * (hi / lo) ** u if p.scale == "log" else lo + u * (hi - lo)
    return out


@pytest.fixture(scope="module")
def runs(cases):
    """Reference (dynamic, dt/4), forced quasi-static and auto on 12 box samples per material."""
    out = {}
    for name in ("pa12_e192", "ps_e23"):
        scene = build_scene(cases[name], absorption=CONSTANT_ABSORPTION)
        values = _box_samples(cases[name], 12, seed=3)
        out[name] = dict(
            scene=scene, values=values,
            ref=simulate(scene, values, fidelity="dynamic", dt=scene.dt / 4),
            qs=simulate(scene, values, fidelity="quasistatic"),
            auto=simulate(scene, values, fidelity="auto"))
    return out


def _errors(res, ref):
    dn = np.max(np.abs(res.neck_ratio - ref.neck_ratio), axis=1)
    dT = np.max(np.abs(res.temperature_K - ref.temperature_K), axis=(1, 2))
    return dn, dT


@pytest.mark.parametrize("name", ["pa12_e192", "ps_e23"])
def test_auto_agrees_with_the_finest_dynamic_run(runs, name):
    r = runs[name]
    assert np.all(r["auto"].status == 0)
    dn, dT = _errors(r["auto"], r["ref"])
    assert dn.max() <= 2e-3, f"|d a/R| per sample {np.round(dn, 5)}, models {r['auto'].model}"
    assert dT.max() <= 1.0
    # and it is not secretly the dynamic model: most samples run quasi-static most of the time
    assert np.mean(r["auto"].model != "dynamic") >= 0.5
    part = np.isfinite(r["auto"].handover_s)
    assert np.median(r["auto"].handover_s[part]) < 0.2 * r["scene"].end_time_s


@pytest.mark.parametrize("name", ["pa12_e192", "ps_e23"])
def test_forced_quasistatic_where_valid_agrees_and_where_invalid_does_not(runs, name):
    r = runs[name]
    max_lag = r["scene"].quasistatic["max_lag"]
    dn, dT = _errors(r["qs"], r["ref"])
    valid = r["qs"].lag <= max_lag
    assert np.all(dn[valid] <= 2e-3) and np.all(dT[valid] <= 1.0)
    # the criterion is an estimate of the error, not a formality: far outside it the model is off
    far = r["qs"].lag > 30 * max_lag
    assert far.sum() >= 3
    assert np.all(dn[far] > max_lag), f"lag {r['qs'].lag[far]}, error {dn[far]}"


def test_auto_never_picks_the_quasistatic_model_where_the_criterion_fails(runs):
    for r in runs.values():
        invalid = r["qs"].lag > r["scene"].quasistatic["max_lag"]
        assert np.all(r["auto"].model[invalid] != "quasistatic")
        assert np.all(r["auto"].lag[np.isfinite(r["auto"].lag)] <= r["scene"].quasistatic["max_lag"])


def test_forced_quasistatic_outside_its_validity_warns(cases, caplog):
    scene = build_scene(cases["ps_e23"], absorption=CONSTANT_ABSORPTION)
    with caplog.at_level(logging.WARNING, logger="sintercal.engine.simulate"):
        res = simulate(scene, {"fluidity": 30.0, "stiffness": 1e-5}, fidelity="quasistatic")
    assert res.lag[0] > scene.quasistatic["max_lag"]
    assert "outside its validity" in caplog.text


def test_auto_keeps_the_parity_law_dynamic(cases):
    scene = build_scene(cases["pa12_isothermal"])
    assert scene.law == "mercurydpm"
    res = simulate(scene, {"fluidity": 1e-3}, fidelity="auto")
    assert res.fidelity == "dynamic" and res.model[0] == "dynamic"


def test_quasistatic_is_cheap_and_stiff_capable(cases):
    """A stiff contact relaxes 10^4 times faster than the sintering; the adaptive steps do not care."""
    scene = build_scene(cases["ps_e23"], absorption=CONSTANT_ABSORPTION)
    res = simulate(scene, {"fluidity": 1e-3, "stiffness": 3e-3}, fidelity="quasistatic")
    relax = scene.matrix({"stiffness": 3e-3})[0]
    assert res.status[0] == 0 and np.all(np.isfinite(res.neck_ratio))
    assert res.qs_steps[0] < 500  # ~10^2 steps where the dynamic model takes ~10^5
    assert res.lag[0] < scene.quasistatic["max_lag"]
    assert np.isfinite(relax).all()


def test_quasistatic_newton_cooling_matches_exponential(cases):
    """No contact, no radiation: T - T_f decays as exp(-t/tau) after the pulse (rtol of the solver)."""
    case = cases["pa12_e192"].with_changes({
        "fixed.initial_neck_ratio": 0.0, "scene.end_time_s": 0.5,
        "integration.output": {"mode": "uniform", "n_times": 101, "rows": 120},
        "integration.quasistatic.rtol": 1e-9, "contact.softening": False,
        "material.thermal_expansion_1_K": 0.0})
    scene = build_scene(case, absorption=CONSTANT_ABSORPTION)
    h = 500.0
    res = simulate(scene, {"convection": h, "emissivity": 0.0, "laser_gain": 5.0, "pulse_start": 0.0},
                   fidelity="quasistatic")
    tau = scene.mass * scene.material["heat_capacity_J_kgK"] / (h * 4 * math.pi * scene.radius**2)
    t, T, t_f = res.times_s, res.temperature_K[0, 0], scene.chamber_temperature_K
    after = np.flatnonzero(t >= 2e-3)
    i0 = after[0]
    expected = t_f + (T[i0] - t_f) * np.exp(-(t[after] - t[i0]) / tau)
    # 1e-5 of the rise: the dense output between adaptive steps, not the steps, limits it
    np.testing.assert_allclose(T[after] - t_f, expected - t_f, rtol=1e-5)
    # the pulse energy arrived exactly: 2 x 0.45 x gain x E_in
    assert res.ledger_J[0, -1, 0] == pytest.approx(0.9 * 5.0 * scene.laser_energy_J, rel=1e-12)


def test_quasistatic_rest_start_relaxes_onto_the_balance(cases):
    """A 'rest' start away from the balance: the overdamped pair moves onto it (no NaN, no rebound)."""
    case = cases["pa12_isothermal"].with_changes({"contact.law": "mercurydpm_stable", "scene.end_time_s": 2.0})
    scene = build_scene(case)
    res = simulate(scene, {"fluidity": 1e-3}, fidelity="quasistatic")
    assert res.status[0] == 0
    x = res.neck_ratio[0]
    assert x[0] == pytest.approx(math.sqrt(2e-5), rel=1e-6)  # the given start
    assert np.all(np.diff(x) >= -1e-12) and x[-1] > 0.03     # pulled in, then sintering
    assert np.any(res.regime[0] == REGIME_VISCOELASTIC)
    # the jump onto the balance is instantaneous only in this model: the criterion says so
    assert res.lag[0] > scene.quasistatic["max_lag"]


def test_hybrid_tail_does_not_drift(cases):
    """A hand-over placed only by the instantaneous lag let the quasi-static tail drift one-signed by
    up to 16x its lag (2.1e-3 in a/R at C1 = 119, k1 = 3.7e-5 N/m, found by benchmarks/engine_fidelity.py):
    the neglected inertial force also biases the sinter force. With the drift term in the criterion
    the hybrid stays within its max_lag of the converged dynamic run."""
    case = cases["ps_e23"].with_changes({"integration.output": {"mode": "uniform", "n_times": 401, "rows": 120}})
    scene = build_scene(case, absorption=CONSTANT_ABSORPTION)
    values = {"fluidity": [119.0, 5.0, 0.5], "stiffness": [3.7e-5, 1e-4, 1e-5]}
    ref = simulate(scene, values, fidelity="dynamic", dt=scene.dt / 8)
    res = simulate(scene, values, fidelity="auto")
    assert list(res.model) == ["hybrid"] * 3
    err = np.max(np.abs(res.neck_ratio - ref.neck_ratio), axis=1)
    assert np.all(err <= 2 * scene.quasistatic["max_lag"]), err  # 2x: the reference's own dt error is ~1.5e-4
    assert np.all(res.lag <= scene.quasistatic["max_lag"])


def test_quasistatic_meets_the_cap_as_an_event(repo_root):
    """The plastic overlap's cap delta* is a kink in the sinter rate. Cut off inside the stages, the
    rate let a PA12 replicate pair creep up to the cap in ever shorter steps (34 378 steps, above the
    default 20 000: the sample ran dynamic throughout under auto), and the cubic Hermite output of a
    long step at the cap dipped a/R by up to 0.013 below it. Met as an event and held there, the pair
    takes < 1500 steps, its neck never shrinks (after the dynamic start's rebound), stays at the cap once there, and the hybrid run agrees
    with the dynamic one (measured: 7e-6)."""
    case = load_case(repo_root / "config/cases/pa12_isothermal_pooled.yaml")
    scene = build_scene(case, "pa12_r25p8")
    values = {"fluidity": [1.3913255, 1.4089117], "separation_distance": [3.1983491e-08, 2.0982742e-08],
              "sinter_adhesion_ratio": [0.07371019, 0.07629817]}
    qs = simulate(scene, values, fidelity="quasistatic")
    auto = simulate(scene, values, fidelity="auto")
    dyn = simulate(scene, values, fidelity="dynamic")
    assert np.all(qs.status == 0) and np.all(qs.qs_steps < 1500), qs.qs_steps
    assert list(auto.model) == ["hybrid"] * 2
    late = scene.times_s > 0.01  # after the dynamic pair's rebound from its start at rest
    for res in (qs, auto, dyn):
        x = res.neck_ratio
        assert np.all(np.diff(x[:, late], axis=1) >= -1e-9)         # sintering only: no dip
        capped = res.regime == REGIME_CAP
        assert np.all(capped[:, -1]) and np.all(np.diff(capped.astype(int), axis=1) >= 0)  # held once reached
        for i in range(2):
            held = x[i, capped[i]]
            assert np.ptp(held) <= 1e-9 * held[0]
    assert np.max(np.abs(auto.neck_ratio - dyn.neck_ratio)) <= 1e-4


@pytest.mark.parametrize("law", ["mercurydpm_stable", "mercurydpm", "paper"])
def test_dynamic_run_resumes_bit_for_bit(cases, law):
    """auto's retries resume the dynamic run where the last hand-over left it (the kernel's
    ``final`` carries every variable it keeps between steps): a run stopped half-way through the
    laser pulse and resumed gives the same bits as one run from the start."""
    from sintercal.engine.pair import _Runner

    scene = build_scene(cases["ps_e23"], absorption=CONSTANT_ABSORPTION)
    values = _box_samples(cases["ps_e23"], 6, seed=5)
    runner = _Runner(scene, scene.matrix(values, law=law), law)
    whole = runner.dynamic(np.full(6, scene.n_steps))
    half = np.array([1, 2, 5, 10, 20, 40]) * scene.n_steps // 100  # during and after the pulse
    first = runner.dynamic(half)
    resumed = runner.dynamic(np.full(6, scene.n_steps), resume=(half, first["final"], first["rows"]))
    assert np.all(whole["status"] == 0) and np.all(resumed["status"] == 0)
    assert np.array_equal(resumed["rows"], whole["rows"], equal_nan=True)
    assert np.array_equal(resumed["final"], whole["final"], equal_nan=True)


def test_dynamic_run_resumes_bit_for_bit_in_a_chain_without_heat(cases):
    """The isothermal pair (no heat: the radii and k1 are the start's): resumed three times, once
    by no step at all, it ends where one run from the start ends, to the bit."""
    from sintercal.engine.pair import _Runner

    scene = build_scene(cases["pa12_isothermal"].with_changes({"scene.end_time_s": 1.0}))
    values = {"fluidity": [0.5, 2.0, 8.0], "separation_distance": [1e-7, 1e-5, 1e-3]}
    runner = _Runner(scene, scene.matrix(values), "mercurydpm")
    whole = runner.dynamic(np.full(3, scene.n_steps))
    stops = [np.array([0.1, 0.3, 0.05]), np.array([0.1, 0.6, 0.5]), np.array([0.7, 0.6, 0.9]), np.ones(3)]
    done = np.zeros(3, dtype=np.int64)
    resume = None
    for stop in stops:
        n = (stop * scene.n_steps).astype(np.int64)
        part = runner.dynamic(n, resume=resume)
        resume, done = (n, part["final"], part["rows"]), n
    assert np.all(part["status"] == 0) and np.all(done == scene.n_steps)
    assert np.array_equal(part["rows"], whole["rows"], equal_nan=True)
    assert np.array_equal(part["final"], whole["final"], equal_nan=True)


def test_a_cap_crossing_in_the_last_step_of_a_run_is_met(repo_root):
    """A step clipped to the run's end that passes the cap is retried to the crossing; where the
    crossing lies in the last 1 % of the step, the sliver rule stretched the retry back to the end,
    and the same step overshot again until max_steps (found at end_time_s = 8.5425 s). Scanned
    over end times about that crossing, every run is met in < 1500 steps."""
    case = load_case(repo_root / "config/cases/pa12_isothermal_pooled.yaml")
    values = {"fluidity": [1.3913255], "separation_distance": [3.1983491e-08], "sinter_adhesion_ratio": [0.07371019]}
    for end in np.linspace(8.53, 8.55, 41):
        scene = build_scene(case.with_changes({"scene.end_time_s": float(end)}), "pa12_r25p8")
        res = simulate(scene, values, fidelity="quasistatic")
        assert res.status[0] == 0 and res.qs_steps[0] < 1500, (end, res.status[0], res.qs_steps[0])


def test_a_pair_held_at_the_cap_while_it_cools_is_reported_at_the_cap(cases):
    """Heated by its pulse, a soft, fluid PS pair reaches the cap near its peak temperature and
    stays there while it cools, the cap delta* = k2max / (k2max - k1(T)) phi_f D rising with the
    stiffening k1(T); the integrator holds delta_p at it. Its rows were written by state alone, at
    which the held delta_p, set at each step's start, reads as below a cap that has risen since:
    none of the 520 rows came out at the cap, although the dynamic run ends there. Reported as
    held, the rows from the first at the cap to the end are at the cap, as the dynamic run's last."""
    scene = build_scene(cases["ps_e23"], absorption=CONSTANT_ABSORPTION)
    values = {"fluidity": [200.0], "surface_tension": [0.035], "stiffness": [1e-4],
              "convection": [300.0], "emissivity": [0.5], "laser_gain": [3.0]}
    qs = simulate(scene, values, fidelity="quasistatic")
    dyn = simulate(scene, values, fidelity="dynamic")
    assert qs.status[0] == 0 and dyn.status[0] == 0
    capped = qs.regime[0] == REGIME_CAP
    assert dyn.regime[0, -1] == REGIME_CAP and capped[-1]
    first = int(np.argmax(capped))
    assert np.all(capped[first:]) and first <= np.argmax(dyn.regime[0] == REGIME_CAP)
    assert np.all(qs.plastic_overlap_m[0, first:] >= qs.plastic_overlap_m[0, first])  # the cap rises


def test_a_hand_over_above_the_cap_starts_at_the_cap(cases):
    """A quasi-static run started from a state whose delta_p lies above the cap (the dynamic
    kernel clips delta_p before its last heat update, after which the cap may have fallen) starts
    held at the cap itself: from 5 % and from 10 % above it, the same rows to the bit. Unclipped,
    its first step's unloading stiffness and elastic force read the excess."""
    from sintercal.engine.pair import _Runner

    scene = build_scene(cases["ps_e23"], absorption=CONSTANT_ABSORPTION)
    values = {"fluidity": [200.0], "surface_tension": [0.035], "stiffness": [1e-4],
              "convection": [300.0], "emissivity": [0.5], "laser_gain": [3.0]}
    runner = _Runner(scene, scene.matrix(values), "mercurydpm_stable")
    whole = runner.dynamic(np.array([scene.n_steps]))
    at = int(np.argmax(whole["rows"][0, :, ROW_REGIME] == REGIME_CAP)) + 1  # once at the cap
    n = np.array([scene.out_steps[at]])
    dyn = runner.dynamic(n)
    assert dyn["status"][0] == 0 and dyn["rows"][0, at - 1, ROW_REGIME] == REGIME_CAP
    start = runner._handover_state(np.array([0]), dyn["final"])
    runs = []
    for excess in (1.05, 1.10):
        y = start.copy()
        y[:, 1] *= excess
        runs.append(runner.quasistatic(rows=np.array([0]), t_start=n * scene.dt, y_start=y))
    assert all(r["status"][0] == 0 for r in runs)
    late = scene.times_s > n[0] * scene.dt
    assert late.sum() >= 3
    a, b = (r["rows"][0, late] for r in runs)
    assert np.array_equal(a, b)
