"""``sintercal export mercurydpm``: parameter values and unit conversions, refusals, the time-step check.

No MercuryDPM is needed: the files are read back as the drivers read them, the values checked
against the posterior summary and against docs/model.md's formulas computed here by hand; the time
step is checked by re-running our explicit law. benchmarks/mercurydpm_export.py runs the drivers.
"""

import math
from dataclasses import replace

import h5py
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from sintercal.cli import main
from sintercal.config import load_case
from sintercal.engine import build_scene, model_values, simulate
from sintercal.export import mercurydpm as X

#: a PA12 E192 posterior median (results/pa12_e192, 12 significant digits as posterior_summary.csv)
PA12_MEDIAN = {"fluidity": 37.2805570412, "surface_tension": 0.0436734308364, "stiffness": 5.62298180319e-05,
               "convection": 307.315645584, "emissivity": 0.507588885402, "laser_gain": 6.97193830458,
               "pulse_start": 0.000667453061317}


def _median(case: dict) -> dict:
    """A median of every calibrated parameter with many digits: inside the box, off its centre."""
    out = {}
    for i, p in enumerate(case.parameters):
        lo, hi = p.lower, p.upper
        w = 0.3 + 0.0123456789 * i
        out[p.name] = (lo ** (1 - w) * hi ** w if p.scale == "log" and lo > 0 else lo + w * (hi - lo))
    return out


def _results(tmp_path, case: dict, median: dict, n_draws: int = 3):
    """A results directory as the pipeline writes it: posterior_summary.csv and posterior.nc."""
    d = tmp_path / "results" / case.name
    d.mkdir(parents=True)
    names = [p.name for p in case.parameters]
    pd.DataFrame({"parameter": names, "q50": [median[n] for n in names]}).to_csv(
        d / "posterior_summary.csv", index=False, float_format="%.12g")
    rng = np.random.default_rng(1)
    draws = {n: (("chain", "draw"), (median[n] * (1 + 0.01 * rng.standard_normal(n_draws)))[None, :]
                 if median[n] != 0 else rng.standard_normal((1, n_draws)) * 1e-3) for n in names}
    xr.Dataset(draws).to_netcdf(d / "posterior.nc", group="posterior", engine="h5netcdf")
    return d


def _absorption_file(path):
    r = np.linspace(-0.12, 1.0, 201)
    with h5py.File(path, "w") as f:
        g = f.create_group("table")
        g["overlap_ratio"] = r
        g["e_abs_particle1"] = 0.45 + 0.01 * r
        g["e_abs_particle2"] = 0.40 - 0.01 * r
    return path


def _damping(mass, k1, e):
    """docs/model.md section 2: gamma_n = -sqrt(2 m k1 / (pi^2 + ln^2 e)) ln e."""
    return -math.sqrt(2.0 * mass * k1 / (math.pi ** 2 + math.log(e) ** 2)) * math.log(e)


def _export_files(tmp_path, case, median, check):
    """Parameter files written through the export's own path with a given time-step check."""
    absorption = (-0.12, 0.0056, np.full(201, 0.45), np.full(201, 0.40))
    scenes, values = {}, {}
    for exp in case.experiments:
        scenes[exp.name] = build_scene(case, experiment=exp.name, absorption=absorption)
        values[exp.name] = model_values(case, {k: np.array([v, v]) for k, v in median.items()}, exp.name)
    checks = {name: check(scene) for name, scene in scenes.items()}
    X.write_export(tmp_path / "out", case=case, scenes=scenes, values=values, n_draws=1,
                   labels=["median", "draw 0"], checks=checks, driver_sources={}, readme="")
    files = {name: tmp_path / "out" / ("parameters.txt" if len(scenes) == 1 else f"parameters_{name}.txt")
             for name in scenes}
    return {name: X.read_parameter_file(f) for name, f in files.items()}


def _unchecked(scene):
    return X.TimeStepCheck(scene.dt, scene.n_steps, 1, 5e-4, 0.05, 0.0, 0.0, checked=False)


@pytest.mark.parametrize("name", ["pa12_e192", "ps_e19", "ps_joint", "pa12_isothermal_pooled"])
def test_parameter_file_round_trips_and_converts_units(repo_root, tmp_path, name):
    case = load_case(repo_root / "config" / "cases" / f"{name}.yaml")
    median = _median(case)
    files = _export_files(tmp_path, case, median, _unchecked)
    mat = case.material
    pop = case.population
    for exp in case.experiments:
        fixed = {**case.fixed, **exp.fixed}
        f = files[exp.name]
        run = dict(zip(f["columns"], f["runs"][0]))
        s = f["scalars"]
        radius = next(r for r in (exp.scene.radius_m, case.scene.radius_m, mat["radius_m"]) if r is not None)
        density = mat["density_kg_m3"] if case.scene.density_kg_m3 is None else case.scene.density_kg_m3
        mass = 4.0 / 3.0 * math.pi * radius ** 3 * density
        k1 = median["stiffness"] if "stiffness" in median else fixed["stiffness"]
        ratio = median.get("sinter_adhesion_ratio", fixed.get("sinter_adhesion_ratio"))  # f_s/k1
        # the calibrated values themselves: the summary's, unchanged
        fluidity = median.get(f"fluidity_{exp.name.split('_')[-1]}", median.get("fluidity"))
        if pop:  # the experiment's pair: the shared value times exp(its effect)
            fluidity = median["fluidity"] * math.exp(median[pop.effects[exp.name]])
        hand = {
            "loadingStiffness": k1, "fluidity": fluidity,
            "unloadingStiffnessMax": fixed["k2max_ratio"] * k1, "cohesionStiffness": fixed["kc_ratio"] * k1,
            "penetrationDepthMax": fixed["plasticity_depth"],
            "sinterAdhesion": ratio * k1,  # f_s = ratio k1 [N/m]
            "dissipation": _damping(mass, k1, fixed["restitution"]),
            "surfTension": median.get("surface_tension", fixed.get("surface_tension", mat["surface_tension_N_m"])),
            "complianceZero": fixed.get("compliance", (1 - mat["poisson_ratio"] ** 2) / mat["youngs_modulus_Pa"]),
            "separationDis": median.get("separation_distance", fixed.get("separation_distance", radius / 4)),
            "initialOverlap": radius * fixed["initial_neck_ratio"] ** 2,  # delta_0 = R x0^2 [m]
        }
        for key in ("convection", "emissivity", "laser_gain", "pulse_start"):
            if key in median:
                hand[{"laser_gain": "laserGain", "pulse_start": "pulseStart"}.get(key, key)] = median[key]
        for key, value in hand.items():
            assert run[key] == pytest.approx(value, rel=1e-12, abs=0.0), (name, exp.name, key)
        assert s["radius"] == radius and s["mass"] == pytest.approx(mass, rel=1e-14)
        assert s["chamberTemperature"] == case.scene.chamber_temperature_C + 273.15  # kelvin
        assert s["meltingTemperature"] == mat["melting_temperature_C"] + 273.15
        assert s["sinterType"] == "VISCOELASTIC_CONTACT"
        # the draw is written too, with its own stiffness-derived values
        draw = dict(zip(f["columns"], f["runs"][1]))
        assert draw["sinterAdhesion"] == pytest.approx(ratio * draw["loadingStiffness"], rel=1e-12)


def test_isothermal_export_round_trips_through_the_cli(repo_root, tmp_path, monkeypatch):
    """The mercurydpm case end to end: the median is the summary's to the last digit, at the case's Δt."""
    monkeypatch.chdir(repo_root)
    case = load_case(repo_root / "config" / "cases" / "pa12_isothermal.yaml")
    median = {"fluidity": 0.123456789012, "separation_distance": 2.34567890123e-07}
    results = _results(tmp_path, case, median, n_draws=13)
    out = tmp_path / "export"
    # 5 draws evenly spaced through the 13: a systematic resample repeats neighbouring samples
    assert main(["export", "mercurydpm", str(results), "--out", str(out), "--draws", "5"]) == 0
    for name in ("SintercalPair.cpp", "SintercalBed.cpp", "SintercalParameters.h", "SintercalSpecies.h",
                 "CMakeLists.txt", "README.md"):
        assert (out / name).is_file()
    f = X.read_parameter_file(out / "parameters.txt")
    assert f["runs"].shape == (6, len(X.RUN_COLUMNS))
    run = dict(zip(f["columns"], f["runs"][0]))
    summary = pd.read_csv(results / "posterior_summary.csv").set_index("parameter")["q50"]
    assert abs(run["fluidity"] - summary["fluidity"]) <= 1e-12 * summary["fluidity"]
    assert abs(run["separationDis"] - summary["separation_distance"]) <= 1e-12 * summary["separation_distance"]
    # hand-computed from the case: k1 = 10 R, m = 4/3 pi R^3 rho, e = 0.1, f_s = 0.0016 k1
    k1, mass = 3.21e-4, 4.0 / 3.0 * math.pi * 32.1e-6 ** 3 * 1000.0
    assert run["loadingStiffness"] == k1
    assert run["sinterAdhesion"] == pytest.approx(0.0016 * k1, rel=1e-15)
    assert run["dissipation"] == pytest.approx(_damping(mass, k1, 0.1), rel=1e-13)
    assert run["initialPlasticOverlap"] == 0.0  # initial_state: rest, as MercuryDPM's driver
    # Δt = t_c/1000 (docs/model.md section 2) and MercuryDPM's 122 rows: every 92108 steps and the last
    assert f["scalars"]["timeStep"] == pytest.approx(1.8094585370294287e-06, rel=1e-15)
    assert f["scalars"]["numberOfTimeSteps"] == 11053031
    steps = f["arrays"]["outputSteps"]
    assert len(steps) == 122 and steps[1] == 92108 and steps[-1] == 11053031
    draws = xr.open_dataset(results / "posterior.nc", group="posterior", engine="h5netcdf")["fluidity"].values.ravel()
    assert f["runs"][1:, f["columns"].index("fluidity")] == pytest.approx(draws[[0, 3, 6, 9, 12]], rel=1e-15)
    assert "SintercalPair parameters.txt 0" in (out / "README.md").read_text()


@pytest.mark.parametrize("name", ["pa12_e192_kinetic", "ps_joint_kinetic"])
def test_kinetic_case_is_refused_naming_the_law(repo_root, tmp_path, monkeypatch, capsys, name):
    monkeypatch.chdir(repo_root)
    case = load_case(repo_root / "config" / "cases" / f"{name}.yaml")
    results = _results(tmp_path, case, _median(case))
    assert main(["export", "mercurydpm", str(results), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "contact.law 'kinetic'" in err and "not a DEM contact law" in err and f"{name}.yaml" in err
    assert not (tmp_path / "x").exists()


def _short_pa12(repo_root, end=0.08):
    """pa12_e192 up to ``end`` [s] (its data cut there), with a smooth absorption table."""
    case = load_case(repo_root / "config" / "cases" / "pa12_e192.yaml")
    exp = case.experiments[0]
    exp = replace(exp, data={k: (t[t <= end], v[t <= end]) for k, (t, v) in exp.data.items()})
    case = replace(case, scene=replace(case.scene, end_time_s=end), experiments=(exp,))
    r = np.linspace(-0.12, 1.0, 201)
    scene = build_scene(case, absorption=(float(r[0]), float(r[1] - r[0]), 0.45 + 0.01 * r, 0.40 - 0.01 * r))
    return case, scene, model_values(case, PA12_MEDIAN), X.measured_times(exp)


def test_time_step_check_reaches_the_stable_curve(repo_root):
    """The chosen Δt: the explicit law there is within the tolerance of the calibrated curve at the
    measured times (recomputed here), and the case's own Δt was not (the choice is not trivial)."""
    case, scene, values, times = _short_pa12(repo_root)
    check = X.check_time_step(scene, values, times, neck_tolerance=5e-4, temperature_tolerance_K=0.05)
    assert check.checked and check.divisor > 1 and check.dt == scene.dt / check.divisor
    assert check.tried[0][2] > 5e-4  # the case's Δt: MercuryDPM's explicit update is not converged there
    ref = simulate(scene, values, n=1)
    trial = X.with_time_step(scene, check.dt, X.bracket_steps(X.all_times(times), check.dt, check.n_steps))
    explicit = simulate(trial, values, n=1, law="mercurydpm", fidelity="dynamic")
    tn, tt = times["neck_ratio"], times["temperature"]
    e_neck = np.max(np.abs(np.interp(tn, explicit.times_s, explicit.neck_ratio[0])
                           - np.interp(tn, ref.times_s, ref.neck_ratio[0])))
    e_temp = np.max(np.abs(np.interp(tt, explicit.times_s, explicit.temperature_K[0, 1])
                           - np.interp(tt, ref.times_s, ref.temperature_K[0, 1])))
    assert e_neck <= 5e-4 and e_temp <= 0.05
    assert e_neck == pytest.approx(check.max_neck_error, rel=1e-12)


def test_time_step_check_refuses_when_the_budget_is_too_small(repo_root):
    case, scene, values, times = _short_pa12(repo_root)
    with pytest.raises(X.ExportRefused, match=r"does not reproduce the calibrated mercurydpm_stable curve.*"
                                              r"budget of 1e\+04 steps; tried dt = 2e-05 s \(4000 steps\)"):
        X.check_time_step(scene, values, times, max_steps=1e4)


def test_explicit_case_keeps_its_time_step_unchecked(repo_root):
    case = load_case(repo_root / "config" / "cases" / "pa12_isothermal.yaml")
    scene = build_scene(case)
    check = X.check_time_step(scene, {}, {"neck_ratio": scene.times_s})
    assert not check.checked and check.dt == scene.dt and check.n_steps == scene.n_steps


def test_bad_tolerance_and_truncated_calibration_are_refused_before_any_work(repo_root, tmp_path, monkeypatch,
                                                                             capsys):
    """A non-positive tolerance is refused at once (it used to search time steps for minutes, then
    report a miss of '<= -1'); a truncated calibration.h5 gives an error naming it, not a traceback."""
    monkeypatch.chdir(repo_root)
    case = load_case(repo_root / "config" / "cases" / "pa12_e192.yaml")
    results = _results(tmp_path, case, PA12_MEDIAN)
    for option in ("--neck-tolerance", "--temperature-tolerance"):
        assert main(["export", "mercurydpm", str(results), option, "-1", "--out", str(tmp_path / "x")]) == 2
        assert f"{option} must be > 0, got -1.0" in capsys.readouterr().err
    h5 = results / "calibration.h5"
    h5.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(200))  # an HDF5 signature, then nothing
    assert main(["export", "mercurydpm", str(results), "--draws", "0", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert f"{h5}: not a readable calibration.h5" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
