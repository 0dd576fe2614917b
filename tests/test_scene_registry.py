"""The scene registry (sintercal.scenes): the pair scenes declare their observables, and a scene
registered from outside -- three particles in a row (tests/scenes/three_in_a_row.py) -- runs
through the problem construction, the filter and its tables without any change to either."""

from dataclasses import replace

import numpy as np
import pytest

from sintercal.calibration import IterativeFilter, summary
from sintercal.config import Case, load_case
from sintercal.errors import ConfigError
from sintercal.problem import observations_from_case, settings_from_config, space_from_case
from sintercal.scenes import SCENE_KINDS, build_model, scene_kind

from scenes.three_in_a_row import THREE_IN_A_ROW, chain, contact_radii, register

ETA_TRUE = 2.0e4           # Pa s
RADII = (30e-6, 40e-6, 50e-6)
X0 = 0.1
NOISE = {"neck_ratio": 0.003, "far_neck_ratio": 0.003, "shrinkage": 2e-4}


def test_pair_scenes_declare_their_observables(repo_root):
    laser = load_case(repo_root / "config/cases/ps_e23.yaml")
    iso = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    assert scene_kind(laser).name == "laser_pair" and scene_kind(iso).name == "isothermal_pair"
    assert set(scene_kind(laser).observables) == {"neck_ratio", "temperature"}
    assert set(scene_kind(iso).observables) == {"neck_ratio"}
    temp = scene_kind(laser).observables["temperature"]
    assert (temp.name, temp.unit, temp.offset, temp.run_key) == ("temperature_K", "K", 273.15, "pair_temperature_K")
    # a series the scene does not observe is refused, naming the case file and key
    first = iso.experiments[0]
    bad = replace(iso, experiments=(replace(first, data={**first.data, "temperature": (
        np.array([1.0, 2.0]), np.array([160.0, 161.0]))}), *iso.experiments[1:]))
    with pytest.raises(ConfigError, match="isothermal_pair scene observes neck_ratio only") as err:
        observations_from_case(bad)
    assert err.value.key == "experiments.0.temperature"
    unknown = replace(iso, scene=replace(iso.scene, kind="four_in_a_square"))
    with pytest.raises(ConfigError, match="unknown scene kind") as err:
        build_model(unknown)
    assert err.value.key == "scene.kind"


def test_three_in_a_row_closed_form():
    """Equal spheres: both necks alike; the shrinkage is 2 gamma t / (eta L0) whatever the radii;
    the smaller contact grows faster, x^2 linear in t at slope gamma / (eta R_c)."""
    t = np.linspace(0.5, 2.0, 4)  # the shrinkage counts from t = 0, not from the first output
    gamma = 0.03
    same = chain(t, [ETA_TRUE], gamma, X0, (40e-6,) * 3)
    np.testing.assert_array_equal(same["neck"][0, 0], same["neck"][0, 1])
    np.testing.assert_allclose(same["neck"][0, 0] ** 2, X0 ** 2 + gamma * t / (ETA_TRUE * 40e-6), rtol=1e-14)
    mixed = chain(t, [ETA_TRUE, 2 * ETA_TRUE], gamma, X0, RADII)
    np.testing.assert_allclose(mixed["shrinkage"], 2 * gamma * t / (np.array([[ETA_TRUE], [2 * ETA_TRUE]])
                                                                     * 2 * sum(RADII)), rtol=1e-12, atol=1e-18)
    assert np.all(mixed["neck"][:, 0, 1:] > mixed["neck"][:, 1, 1:])  # contact (1,2) has the smaller R_c
    np.testing.assert_allclose(contact_radii((1.0, 1.0, 3.0)), [1.0, 1.5])


def test_small_necks_follow_the_engine_kinetic_law(repo_root):
    """The analytic limit the scene stands on: for equal spheres and small necks, x^2 - x0^2 =
    gamma t / (eta R) is the engine's kinetic pair (Pokluda) at constant viscosity, to O(x^2)."""
    from sintercal.engine import build_scene, simulate

    loaded = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    case = replace(loaded, contact=replace(loaded.contact, law="kinetic"))
    scene = build_scene(case)
    gamma, radius = scene.base["surface_tension"], scene.radius  # the case fixes its own gamma
    t_end = scene.times_s[-1]
    eta = gamma * t_end / (radius * (0.1 ** 2 - 0.05 ** 2))  # the neck grows from 0.05 to 0.1
    res = simulate(scene, {"viscosity": eta, "viscosity_reference_temperature": scene.chamber_temperature_K,
                           "initial_neck_ratio": 0.05, "neck_lag_length": 0.0})
    x = chain(scene.times_s, [eta], gamma, 0.05, (radius,) * 3)["neck"][0, 0]
    assert res.status[0] == 0 and 0.099 < x[-1] < 0.101
    assert np.all(np.abs(res.neck_ratio[0] / x - 1.0) <= x ** 2)


def _twin_case(repo_root, folder) -> Case:
    """A case file of the three-particle row in ``folder``: one calibrated viscosity, its three
    series simulated at ETA_TRUE with Gaussian noise (fixed seed) and written as CSV files read by
    ``experiments[].series`` (each its own value column); the scene's radii are a setting of its
    own kind (``scene.radii_m``). Everything else is the isothermal PA12 case's."""
    import pandas as pd
    import yaml

    doc = yaml.safe_load((repo_root / "config/cases/pa12_isothermal.yaml").read_text())
    material = load_case(repo_root / "config/cases/pa12_isothermal.yaml").material
    t = np.linspace(0.1, 2.0, 20)
    truth = chain(t, [ETA_TRUE], material["surface_tension_N_m"], X0, RADII)
    rng = np.random.default_rng(3)
    exact = {"neck_ratio": truth["neck"][0, 0], "far_neck_ratio": truth["neck"][0, 1],
             "shrinkage": truth["shrinkage"][0]}
    series = {}
    for name, values in exact.items():
        column = f"measured_{name}"
        pd.DataFrame({"time_s": t, column: values + NOISE[name] * rng.standard_normal(t.size)}).to_csv(
            folder / f"row_{name}.csv", index=False, float_format="%.17g")
        series[name] = {"file": f"row_{name}.csv", "column": column}
    doc.update(name="three_in_a_row_twin", fixed={"initial_neck_ratio": X0},
               material=str(repo_root / "config/materials" / f"{doc['material']}.yaml"),
               parameters=[{"name": "viscosity", "unit": "Pa s", "lower": 1e3, "upper": 1e6, "scale": "log"}],
               scene={**doc["scene"], "kind": THREE_IN_A_ROW.name, "radii_m": list(RADII)},
               experiments=[{"name": "row", "series": series}])
    doc.pop("population", None)
    path = folder / "three_in_a_row_twin.yaml"
    path.write_text(yaml.safe_dump(doc))
    case = load_case(path)
    assert case.scene.extra["radii_m"] == RADII and case.parameters[0].model == "viscosity"
    for name in exact:  # read from the files, to the last digit written
        np.testing.assert_array_equal(case.experiments[0].data[name][0], t)
        assert case.experiments[0].data_files[name] == str(folder / f"row_{name}.csv")
    return case


def test_a_series_of_any_observable_is_read_from_its_own_column(repo_root, tmp_path):
    """``experiments[].series``: a file and a column per observable; a series given twice, a
    missing column and an experiment without any series are refused, naming file and key."""
    import pandas as pd
    import yaml

    register()
    case = _twin_case(repo_root, tmp_path)
    assert sorted(case.experiments[0].data) == ["far_neck_ratio", "neck_ratio", "shrinkage"]
    path = tmp_path / "three_in_a_row_twin.yaml"
    doc = yaml.safe_load(path.read_text())
    row = doc["experiments"][0]
    for change, match, key in (
            (lambda e: e.update(neck_ratio="row_neck_ratio.csv"), "given twice", "experiments.0.series.neck_ratio"),
            (lambda e: e["series"]["shrinkage"].update(column="shrink"), "missing column 'shrink'", "shrink"),
            (lambda e: e.pop("series"), "needs a measured series", "experiments.0")):
        bad = yaml.safe_load(yaml.safe_dump(row))
        change(bad)
        path.write_text(yaml.safe_dump({**doc, "experiments": [bad]}))
        with pytest.raises(ConfigError, match=match) as err:
            load_case(path)
        assert err.value.key == key and err.value.file.endswith(".yaml" if key.startswith("exp") else ".csv")
    # the neck ratio's unit check holds for a column of any name
    values = np.full(20, 40.0)  # percent, not a/R
    pd.DataFrame({"time_s": np.linspace(0.1, 2.0, 20), "measured_neck_ratio": values}).to_csv(
        tmp_path / "row_neck_ratio.csv", index=False)
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="must lie in") as err:
        load_case(path)
    assert err.value.key == "measured_neck_ratio"


def test_three_in_a_row_calibrates_through_problem_filter_and_tables(repo_root, tmp_path):
    register()
    assert SCENE_KINDS["three_in_a_row"] is THREE_IN_A_ROW
    case = _twin_case(repo_root, tmp_path)
    space, obs = space_from_case(case), observations_from_case(case)
    assert sorted(e.name for e in obs) == ["row.far_neck_ratio", "row.neck_ratio", "row.shrinkage"]
    model = build_model(case)
    settings = settings_from_config({"n_samples": 100, "max_num_components": 1, "posterior_ess": 300}, case)
    records = IterativeFilter(space, obs, settings, seed=0).run(model, 20)
    last = [r for r in records if r.analysed][-1]
    assert last.converged and last.beta == 1.0

    # the posterior mean equals a quadrature of the same likelihood over the log-uniform prior
    grid = np.geomspace(1.5e4, 2.7e4, 1201)
    sims = model(grid[:, None])
    ll = sum(e.noise.log_likelihood(sims[e.name][1][:, 0, np.searchsorted(sims[e.name][0], e.times)]
                                    - e.values[0], e.times) for e in obs)
    w = np.exp(ll - ll.max())
    w /= w.sum()
    exact_mean = float(w @ grid)
    post = last.posterior
    assert abs(post.mean[0] - exact_mean) < 3 * post.mean_se[0], (post.mean, exact_mean, post.mean_se)
    assert abs(post.mean[0] - ETA_TRUE) < 4 * post.std[0]  # the twin's truth, within the noise

    # the calibration's tables, with the scene's own series and units
    pool = summary.pooled(records)
    units = {o.name: o.unit for o in THREE_IN_A_ROW.observables.values()}
    pred = summary.predictive_table(obs, pool, units)
    rmse = summary.rmse_table(pred).set_index("series")
    assert set(rmse.index) == {"row.neck_ratio", "row.far_neck_ratio", "row.shrinkage"}
    for name, sigma in NOISE.items():  # the posterior median misses the data by the noise, not more
        assert 0.5 * sigma < rmse.loc[f"row.{name}", "rmse_q50"] < 1.5 * sigma
    table = summary.posterior_table(space, last)
    assert len(table) == 1 and np.isfinite(table.select_dtypes("number").to_numpy()).all()

    # the batch files keep the scene's own arrays (units declared by its runs)
    from sintercal.io.batch import read_batches, write_batch
    from sintercal.scenes import to_simulations

    theta = last.samples[:4]
    runs = model.runs(theta)
    write_batch(tmp_path / "b.h5", case=case.name, iteration=0, batch=0, rows=slice(0, 4), samples=theta,
                names=["viscosity"], units=["Pa s"], runs=runs)
    back_theta, back = read_batches([tmp_path / "b.h5"])
    np.testing.assert_array_equal(back_theta, theta)
    for name, (times, curves) in to_simulations(case, runs, THREE_IN_A_ROW).items():
        np.testing.assert_array_equal(to_simulations(case, back, THREE_IN_A_ROW)[name][1], curves)


def test_a_case_file_may_name_its_scene_kind(repo_root, tmp_path):
    """``scene.kind`` of a case file selects the kind; a kind the registry lacks is refused."""
    import yaml

    doc = yaml.safe_load((repo_root / "config/cases/pa12_isothermal.yaml").read_text())
    doc["material"] = str(repo_root / "config/materials" / f"{doc['material']}.yaml")
    for exp in doc["experiments"]:
        exp["neck_ratio"] = str((repo_root / "config/cases" / exp["neck_ratio"]).resolve())
    for kind, ok in (("isothermal_pair", True), ("laser_pair", True), ("nine_in_a_cube", False)):
        doc["scene"]["kind"] = doc["name"] = kind
        path = tmp_path / f"{kind}.yaml"
        path.write_text(yaml.safe_dump(doc))
        case = load_case(path)
        if ok:
            assert scene_kind(case).name == kind
        else:
            with pytest.raises(ConfigError, match="unknown scene kind") as err:
                scene_kind(case)
            assert err.value.key == "scene.kind" and err.value.file == str(path)


def test_three_in_a_row_runs_through_the_workflows_calibration_and_writers(repo_root, tmp_path):
    """The workflow's own path, not only the filter: the case file is calibrated by
    ``pipeline.calibrate_case`` into a store and every table is written by
    ``pipeline.write_case_outputs`` (calibration.h5, the CSVs, posterior.nc), in the scene's own
    series and units, with no laser, no absorption table and no trace."""
    import h5py
    import pandas as pd

    import arviz as az

    from sintercal import pipeline

    register()
    case = _twin_case(repo_root, tmp_path)
    filter_cfg = {"n_samples": 100, "max_num_components": 1, "posterior_ess": 300}
    case, space, obs, settings, store = pipeline.calibrate_case(
        case.source_file, None, filter_cfg, 20, 11, tmp_path / "store")
    names = ("iterations", "posterior", "predictive", "samples", "rmse", "correlation", "evidence", "energy")
    out = {name: tmp_path / f"{name}.csv" for name in names}
    out.update(h5=tmp_path / "calibration.h5", netcdf=tmp_path / "posterior.nc")
    pipeline.write_case_outputs(case, space, obs, settings, store, out, workflow_config={"filter": filter_cfg},
                                seed=11, root_seed=11, raytrace_path=None, absorption_path=None, table_points=8)
    posterior = pd.read_csv(out["posterior"]).set_index("parameter")
    assert bool(posterior.loc["viscosity", "at_posterior"])
    q05, q95 = posterior.loc["viscosity", ["q05", "q95"]]
    assert q05 < ETA_TRUE < q95  # the twin's truth inside the 90 % interval
    rmse = pd.read_csv(out["rmse"]).set_index("series")
    assert sorted(rmse.index) == ["row.far_neck_ratio", "row.neck_ratio", "row.shrinkage"]
    for name, sigma in NOISE.items():  # the posterior median misses the data by the noise, not more
        assert 0.5 * sigma < rmse.loc[f"row.{name}", "rmse_q50"] < 1.5 * sigma
        assert rmse.loc[f"row.{name}", "inside_90_measured"] >= 0.7  # white noise: the band holds it
    predictive = pd.read_csv(out["predictive"])
    assert set(predictive["observable"]) == {"neck_ratio", "far_neck_ratio", "shrinkage"}
    assert set(predictive["unit"]) == {"-"} and predictive["regime"].isna().all()  # no stages here
    assert pd.read_csv(out["energy"]).empty  # no laser, no energy ledger
    with h5py.File(out["h5"]) as f:
        assert "raytrace" not in f and sorted(f["experiment"]) == sorted(rmse.index)
    idata = az.from_netcdf(out["netcdf"])
    assert idata.log_likelihood["measurements"].shape[-1] == 60  # 3 series x 20 points, pointwise
