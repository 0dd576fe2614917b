"""HDF5 store layout, round trip, per-job files (the step API from disk) and settings symmetry."""

import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from sintercal.calibration import (FilterSettings, IterativeFilter, ParameterSpace, analyse,
                                   filter_step, propose, read_metadata, read_records, start,
                                   write_record)
from sintercal.calibration.store import DirectoryStore
from sintercal.errors import ConfigError

sys.path.insert(0, str(Path(__file__).parent / "data" / "calibration"))
import toy  # noqa: E402
from toy import assert_identical as _assert_identical  # noqa: E402

SETTINGS = {"likelihood": "grainlearning", "n_samples": 30, "max_num_components": 2}


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    path = tmp_path_factory.mktemp("store") / "filter"
    f = IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=7)
    f.run(toy.model, 3, store=path)
    return path, f.records


def test_layout(stored):
    path, recs = stored
    assert sorted(p.name for p in path.iterdir()) == [
        "iteration_000.h5", "iteration_001.h5", "iteration_002.h5", "iteration_003.h5", "run.h5"]
    with h5py.File(path / "run.h5", "r") as f:
        assert f.attrs["schema_version"] == 3
        assert json.loads(f.attrs["settings"])["n_samples"] == 30
        assert f.attrs["root_seed"] == 7 and "scikit_learn_version" in f.attrs
    files = {k: h5py.File(path / f"iteration_{k:03d}.h5", "r") for k in range(4)}
    with files[0], files[1], files[2], files[3]:
        assert all(list(files[k]["iterations"]) == [f"{k:03d}"] for k in range(4))
        g = files[1]["iterations/001"]
        assert list(g["params"].attrs["names"]) == ["a", "b", "c"]
        assert list(g["params"].attrs["scale"]) == ["linear", "log", "linear"]
        assert list(g["params"].attrs["units"]) == ["m", "s", "K"]
        assert g["params"].shape == (30, 3)
        assert g["proposal"].attrs["kind"] == "gaussian_mixture"
        k = g["proposal/weights"].shape[0]
        assert g["proposal/means"].shape == (k, 3) and g["proposal/covariances"].shape == (k, 3, 3)
        assert g["simulations/toy/curves"].shape == (30, 2, 101)
        assert g["analysis"].attrs["ess"] == pytest.approx(0.3, abs=0.01)
        assert g["analysis"].attrs["sigma"] == recs[1].sigma
        # one attribute name, plain CF strings: units of every array, at_bound names as strings
        assert g["simulations/toy/times"].attrs["units"] == "s"
        assert g["simulations/toy/curves"].attrs["units"] == "1"
        assert all(g[f"analysis/{k}"].attrs["units"] == "1" for k in ("chi2", "log_likelihood", "weights"))
        assert list(g["posterior/q50"].attrs["units"]) == ["m", "s", "K"]
        assert list(g["posterior/var_se"].attrs["units"]) == ["(m)^2", "(s)^2", "(K)^2"]
        assert g["posterior"].attrs["at_bound"].dtype.kind in "OSU"
        assert not any("unit" in d.attrs for d in (g["params"], g["simulations/toy/curves"]))
        for name in ("mean", "std", "q05", "q50", "q95", "best"):
            assert g[f"posterior/{name}"].shape == (3,)
        assert files[0]["iterations/000/proposal"].attrs["kind"] == "uniform"
        assert files[3]["iterations/003"].attrs["status"] == "proposed"
        assert "analysis" not in files[3]["iterations/003"]

        def no_objects(name, obj):  # plain numeric arrays only: nothing pickled or opaque
            if isinstance(obj, h5py.Dataset):
                assert obj.dtype.kind in "fiub", (name, obj.dtype)
        for f in files.values():
            f.visititems(no_objects)


def test_round_trip(stored):
    path, recs = stored
    _assert_identical(recs, DirectoryStore(path).read())
    back = DirectoryStore(path).read()[2]
    assert back.posterior.names == ("a", "b", "c")
    np.testing.assert_array_equal(back.posterior.q95, recs[2].posterior.q95)
    np.testing.assert_array_equal(back.simulations["toy"][1], recs[2].simulations["toy"][1])
    assert read_metadata(path / "run.h5")["root_seed"] == 7


def test_extend_equals_longer_run(tmp_path, stored):
    path, recs = stored
    ext = tmp_path / "ext"
    shutil.copytree(path, ext)
    f = IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=7)
    longer = f.run(toy.model, 5, store=ext)
    _assert_identical(recs[:3], longer[:3])
    g = IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=7)
    _assert_identical(longer, g.run(toy.model, 5))


def test_truncated_iteration_is_named_and_recomputed(tmp_path, stored, caplog):
    """A damaged iteration file is reported by name and it and later ones are recomputed,
    giving the same run as an undamaged resume."""
    path, recs = stored
    bad = tmp_path / "bad"
    shutil.copytree(path, bad)
    with open(bad / "iteration_002.h5", "r+b") as f:
        f.truncate(1000)
    with caplog.at_level("WARNING", logger="sintercal.calibration"):
        again = IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=7).run(
            toy.model, 3, store=bad)
    assert any("iteration_002.h5: unreadable" in r.getMessage() for r in caplog.records)
    assert (bad / "iteration_002.h5.unreadable").exists()
    _assert_identical(recs, again)


def test_resume_with_other_settings_refused(tmp_path, stored):
    path, _ = stored
    other = tmp_path / "other"
    shutil.copytree(path, other)
    f = IterativeFilter(toy.space(), toy.observations(), {**SETTINGS, "ess_target": 0.5}, seed=7)
    with pytest.raises(ConfigError, match="different value") as e:
        f.run(toy.model, 4, store=other)
    assert e.value.key == "settings"
    with pytest.raises(ConfigError, match="root_seed"):
        IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=8).run(toy.model, 4,
                                                                              store=other)


def test_step_api_one_file_per_job(tmp_path, stored):
    """The pipeline's jobs: sample -> (simulate -> filter -> propose) x n, each its own file."""
    _, recs = stored
    space = ParameterSpace.from_dict(json.loads(json.dumps(toy.space().to_dict())))
    settings = FilterSettings.from_dict(yaml.safe_load(yaml.safe_dump(SETTINGS)))
    obs = toy.observations()
    write_record(tmp_path / "samples_000.h5", start(space, settings, seed=7), space)
    for k in range(3):
        (rec,) = read_records(tmp_path / f"samples_{k:03d}.h5")           # dem_batch + gather
        rec.simulations = toy.model(rec.samples)
        history = read_records([tmp_path / f"filter_{j:03d}.h5" for j in range(k)])
        done = analyse(space, obs, settings, rec, history=history)         # filter job
        write_record(tmp_path / f"filter_{k:03d}.h5", done, space)
        (done,) = read_records(tmp_path / f"filter_{k:03d}.h5")            # propose job
        nxt = propose(space, settings, done, history)
        write_record(tmp_path / f"samples_{k + 1:03d}.h5", nxt, space)
    files = [tmp_path / f"filter_{j:03d}.h5" for j in range(3)] + [tmp_path / "samples_003.h5"]
    _assert_identical(recs, read_records(files))
    # filter_step = analyse + propose in one call, from plain arrays
    first = start(space, settings, seed=7)
    done, nxt = filter_step(space, obs, settings, first, toy.model(first.samples), history=[])
    _assert_identical(recs[:1], [done])
    assert np.array_equal(nxt.samples, recs[1].samples) and not nxt.analysed


def test_settings_dict_and_yaml_symmetry():
    s = FilterSettings(n_samples=60, ess_target=0.25, cov_scale="per_step",
                       weight_concentration_prior=0.1)
    d = s.to_dict()
    assert FilterSettings.from_dict(d) == s
    assert FilterSettings.from_dict(yaml.safe_load(yaml.safe_dump(d))) == s
    assert FilterSettings().to_dict()["ess_target"] == 0.3
    space = toy.space()
    assert ParameterSpace.from_dict(yaml.safe_load(yaml.safe_dump(space.to_dict()))).names == \
        space.names


def test_tables(tmp_path, stored):
    from sintercal.calibration import (column_name, iterations_table, posterior_table,
                                       samples_table)
    _, recs = stored
    space = toy.space()
    it = iterations_table(recs)
    assert list(it.iteration) == [0, 1, 2] and np.allclose(it.ess_per_iteration_n, 0.3, atol=0.01)
    np.testing.assert_allclose(it.ess_pooled, it.ess_per_iteration_n * it.n_samples, rtol=1e-12)
    assert it.sigma.tolist() == [r.sigma for r in recs[:3]]
    assert list(it.columns[:14]) == ["iteration", "n_samples", "n_failed", "beta", "sigma",
                                     "ess_per_iteration_n", "ess_target", "ess_pooled", "at_posterior", "log_evidence",
                                     "log_evidence_se", "n_components", "converged", "root_seed"]
    assert {"q05_a", "q50_b", "q95_c"} <= set(it.columns)
    assert it.converged.tolist() == [r.converged for r in recs[:3]]
    post = posterior_table(space, recs[2])
    assert list(post.parameter) == ["a", "b", "c"]
    np.testing.assert_array_equal(post["q95"], recs[2].posterior.q95)
    smp = samples_table(space, recs)
    assert len(smp) == 90 and list(smp.columns[2:5]) == ["a_m", "b_s", "c_k"]
    assert np.isclose(smp.weight.sum(), 1.0)
    smp.to_csv(tmp_path / "samples.csv", index=False, float_format="%.17g")
    back = __import__("pandas").read_csv(tmp_path / "samples.csv")
    np.testing.assert_array_equal(back["b_s"].to_numpy(), smp["b_s"].to_numpy())
    assert column_name("C1", "1/(Pa*s)") == "c1_1_per_pa_s"
    assert column_name("h", "W/(m^2*K)") == "h_w_per_m2_k"


def test_posterior_predictive_band(stored):
    from sintercal.calibration import pooled, predictive_table
    _, recs = stored
    table = predictive_table(toy.observations(), pooled(recs[:3]))
    data = table[table["grid"] == "data"]
    assert len(data) == 2 * 25 and set(data["observable"]) == {"length_m", "temperature_K"}
    assert np.all(data["q05"] <= data["q50"]) and np.all(data["q50"] <= data["q95"])
    # after 3 iterations the band covers the data ...
    assert np.all((data["q05"] <= data["experiment"]) & (data["experiment"] <= data["q95"]))
    width = data.groupby("observable").apply(lambda g: np.mean(g["q95"] - g["q05"]))
    assert np.all(width < 0.35) and np.all(width > 0.05), width  # ... and is not vacuous
    model = table[table["grid"] == "model"]
    assert model["experiment"].isna().all() and len(model) > 0


def test_engine_diagnostics_are_written_whole_and_a_damaged_one_is_skipped(tmp_path, caplog):
    """dem_NNN.h5 beside a store appear only complete (temporary file, then rename); a truncated
    one is reported and its wall time left out instead of failing the case's outputs."""
    import numpy as np

    from sintercal.io.batch import read_wall_times_of_store, write_batch

    run = {"times_s": np.array([0.0, 1.0]), "neck_ratio": np.zeros((2, 2)),
           "temperature_K": np.zeros((2, 2, 2)), "pair_temperature_K": np.zeros((2, 2)),
           "status": np.zeros(2, dtype=np.int64), "handover_s": np.zeros(2), "lag": np.zeros(2),
           "wall_time_s": 0.25, "dt_s": 1e-3, "fidelity": "dynamic"}
    for i in range(3):
        write_batch(tmp_path / f"dem_{i:03d}.h5", case="c", iteration=i, batch=0, rows=slice(0, 2),
                    samples=np.zeros((2, 1)), names=["a"], units=["m"], runs={"e": run})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem_000.h5", "dem_001.h5", "dem_002.h5"]
    with h5py.File(tmp_path / "dem_000.h5", "r") as f:  # the one units convention of every file
        assert f["e/neck_ratio"].attrs["units"] == "1" and f["e/temperature_K"].attrs["units"] == "K"
        assert f["e/times_s"].attrs["units"] == "s" and "unit" not in f["e/lag"].attrs
    with open(tmp_path / "dem_001.h5", "r+b") as f:
        f.truncate(96)
    assert read_wall_times_of_store(tmp_path) == {0: 0.25, 2: 0.25}
    assert "dem_001.h5: unreadable engine diagnostics" in caplog.text


def test_missing_engine_diagnostics_are_regenerated_on_resume(tmp_path, caplog, repo_root):
    """A dem_NNN.h5 whose write failed (a full disk) is written again when the case resumes, from
    the same samples: the same per-sample diagnostics, and the posterior untouched. The file keeps
    no time series (the iteration file beside it holds the curves the filter scored)."""
    import logging

    import numpy as np

    from sintercal.pipeline import calibrate_case

    case = repo_root / "config" / "cases" / "pa12_isothermal.yaml"
    cfg = {"n_samples": 4, "posterior_ess": 8}
    _, _, _, _, store = calibrate_case(case, None, cfg, 2, 7, tmp_path)
    lost = store.path / "dem_001.h5"
    keys = ("status", "handover_s", "lag")
    with h5py.File(lost, "r") as f:
        before = {k: f[f"pa12_isothermal/{k}"][()] for k in keys}
        assert set(f["pa12_isothermal"]) == set(keys)
        assert f["pa12_isothermal"].attrs["wall_time_s"] > 0 and f["params"].shape[0] == 4
    lost.unlink()
    with caplog.at_level(logging.INFO, logger="sintercal.pipeline"):
        calibrate_case(case, None, cfg, 2, 7, tmp_path)
    assert "engine diagnostics of iteration 1 were missing; regenerated" in caplog.text
    with h5py.File(lost, "r") as f:
        for k in keys:
            np.testing.assert_array_equal(f[f"pa12_isothermal/{k}"][()], before[k])
