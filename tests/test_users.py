"""What a user of a copied project sees: materials and data read from the project, bad inputs refused
with the file, key and value named, settings that reach the code, tables and figures that read well."""

import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from sintercal.config import load_case, load_material
from sintercal.errors import ConfigError


@pytest.fixture
def project(repo_root, tmp_path):
    """A copy of the project's config/ and data/experimental/ outside the source tree."""
    shutil.copytree(repo_root / "config", tmp_path / "config")
    shutil.copytree(repo_root / "data/experimental", tmp_path / "data/experimental")
    return tmp_path


def _set_yaml(path: Path, key: str, old: str, new: str) -> None:
    text = path.read_text()
    assert f"{key}: {old}" in text
    path.write_text(text.replace(f"{key}: {old}", f"{key}: {new}"))


# ------------------------------------------------------------- materials next to the case


def test_material_edit_in_a_copied_project_is_used(project):
    from sintercal.engine import build_scene

    _set_yaml(project / "config/materials/ps.yaml", "radius_m", "60.0e-6", "30.0e-6")
    case = load_case(project / "config/cases/ps_e23.yaml")
    assert case.material["radius_m"] == 30.0e-6
    assert Path(case.material["source_file"]).resolve() == (project / "config/materials/ps.yaml").resolve()
    scene = build_scene(case, absorption=(0.0, 1.0, np.zeros(2), np.zeros(2)))
    assert scene.radius == 30.0e-6
    # mass follows the edited radius: m = 4/3 pi R^3 rho
    assert scene.mass == pytest.approx(4.0 / 3.0 * np.pi * (30.0e-6) ** 3 * 1040.0, rel=1e-12)


def test_material_by_relative_path_from_the_case(project):
    shutil.copy(project / "config/materials/ps.yaml", project / "config/cases/ps_small.yaml")
    _set_yaml(project / "config/cases/ps_small.yaml", "radius_m", "60.0e-6", "45.0e-6")
    case_file = project / "config/cases/ps_e19.yaml"
    _set_yaml(case_file, "material", "ps", "ps_small.yaml")
    assert load_case(case_file).material["radius_m"] == 45.0e-6


@pytest.mark.parametrize("key, old, new", [
    ("radius_m", "60.0e-6", "-60.0e-6"),
    ("density_kg_m3", "1040.0", "-1040.0"),
    ("melting_temperature_C", "100.0", "-300.0"),
])
def test_unphysical_material_is_refused_naming_file_key_value(project, key, old, new):
    material = project / "config/materials/ps.yaml"
    _set_yaml(material, key, old, new)
    with pytest.raises(ConfigError) as err:
        load_case(project / "config/cases/ps_e19.yaml")
    message = str(err.value)
    assert str(material) in message and f"key '{key}'" in message and str(float(new)) in message
    with pytest.raises(ConfigError, match=key):
        load_material("ps", project / "config/materials")


def test_unknown_material_lists_the_project_materials(project):
    case_file = project / "config/cases/ps_e19.yaml"
    _set_yaml(case_file, "material", "ps", "pb")
    with pytest.raises(ConfigError) as err:
        load_case(case_file)
    message = str(err.value)
    assert str(case_file) in message and "'pb'" in message and "pa12, ps" in message
    assert str(project / "config/materials") in message


# ------------------------------------------------------------- data plausible for the scene


def test_temperature_file_in_kelvin_is_refused(project):
    path = project / "data/experimental/ps_e23_temperature.csv"
    frame = pd.read_csv(path, comment="#")
    frame["temperature_C"] += 273.15
    frame.to_csv(path, index=False)
    with pytest.raises(ConfigError) as err:
        load_case(project / "config/cases/ps_e23.yaml")
    message = str(err.value)
    assert str(path) in message and "temperature_C" in message and "326.15" in message
    assert "kelvin" in message and "degC" in message


def test_temperature_far_from_the_chamber_is_refused(project):
    case_file = project / "config/cases/ps_e23.yaml"
    _set_yaml(case_file, "chamber_temperature_C", "53.0", "120.0")  # first data point: 53 degC
    with pytest.raises(ConfigError) as err:
        load_case(case_file)
    message = str(err.value)
    assert "ps_e23_temperature.csv" in message and "-67.00 K" in message and "kelvin" not in message
    _set_yaml(case_file, "chamber_temperature_C", "120.0", "60.0")  # 7 K off: within the tolerance
    assert load_case(case_file).scene.chamber_temperature_C == 60.0


@pytest.mark.parametrize("value", [-0.01, 1.4, 14.7])  # 1.4: the bound itself (digitised pairs reach 1.305)
def test_neck_ratio_outside_its_range_is_refused(project, value):
    path = project / "data/experimental/ps_e19_neck.csv"
    frame = pd.read_csv(path, comment="#")
    frame.loc[3, "neck_ratio"] = value
    frame.to_csv(path, index=False)
    with pytest.raises(ConfigError) as err:
        load_case(project / "config/cases/ps_e19.yaml")
    message = str(err.value)
    assert str(path) in message and "neck_ratio" in message and "row 4" in message and repr(value) in message


def test_full_coalescence_and_point_contact_neck_ratios_are_accepted(repo_root):
    # the isothermal series runs from a point contact (0) to near full coalescence (1.274 < 2^(1/3))
    values = load_case(repo_root / "config/cases/pa12_isothermal.yaml").experiments[0].data["neck_ratio"][1]
    assert values.min() == 0.0 and values.max() == pytest.approx(1.274)


# ------------------------------------------------------------- the case's beam reaches the tracer


def test_beam_radius_set_in_the_case_reaches_the_tracer(project):
    from sintercal.io.absorption import trace_key, trace_spec
    from sintercal.optics import DoubletOptics, trace_doublet

    case_file = project / "config/cases/ps_e19.yaml"
    before = trace_spec(load_case(case_file), {}, seed=1, table_points=11)
    doc = yaml.safe_load(case_file.read_text())
    doc["scene"]["laser"].update(spot_radius_m=10.0e-6, beam_angle_from_normal_deg=0.0)
    case_file.write_text(yaml.safe_dump(doc))
    spec = trace_spec(load_case(case_file), {}, seed=1, table_points=11)
    assert before["material"]["laser"] == {"spot_radius_m": 20.0e-6, "beam_angle_from_normal_deg": 30.0}
    assert spec["material"]["laser"] == {"spot_radius_m": 10.0e-6, "beam_angle_from_normal_deg": 0.0}
    assert trace_key(spec) != trace_key(before)
    # a gap r = delta/(2R) = -0.25 between the spheres: the material's 20 um beam (miss ratio
    # -R_L/R = -1/3) hits them, the case's 10 um beam (miss ratio -1/6) passes through the gap
    wide, narrow = (DoubletOptics.from_material(s["material"]) for s in (before, spec))
    assert narrow.miss_overlap_ratio == pytest.approx(-1.0 / 6.0)
    assert trace_doublet(-0.25, wide, 2000, seed=3).e_abs_total > 0.01
    assert trace_doublet(-0.25, narrow, 2000, seed=3).e_abs_total == 0.0


# ------------------------------------------------------------- tables at meaningful precision


def test_table5_writes_energy_19_uj_and_hdf5_keeps_full_precision(repo_root, tmp_path):
    import h5py

    from sintercal.io.absorption import read_raytrace, write_raytrace
    from sintercal.io.tables import read_csv, table5_rows, write_csv

    case = load_case(repo_root / "config/cases/ps_e19.yaml")
    names = [p.name for p in case.parameters]
    third = 1.0 / 3.0
    post = pd.DataFrame({"parameter": names, "unit": [p.unit for p in case.parameters],
                         **{c: third for c in ("mean", "std", "q05", "q50", "q95", "best")}})
    rows = table5_rows(case, post)
    assert rows["energy_uJ"].iloc[0] == 19.0  # J -> uJ once: 19.0e-6 * 1e6 is 19 exactly
    rows["energy_uJ"] = 19 * 1e-6 * 1e6  # a unit round trip's last bit: 18.999999999999996 ...
    write_csv(rows, tmp_path / "table5.csv")
    lines = (tmp_path / "table5.csv").read_text().splitlines()
    assert lines[1].split(",")[2] == "19"  # ... but is written as 19
    assert lines[1].split(",")[5] == "0.333333333333"  # 12 significant digits
    assert read_csv(tmp_path / "table5.csv")["mean"].iloc[0] == pytest.approx(third, rel=1e-12)

    sweep = pd.DataFrame({c: np.full(3, third) for c in ("overlap_ratio", "e_abs_particle1", "e_abs_particle2",
                                                          "std_error", "escaped", "cut_off",
                                                          "change_on_doubling", "seconds")})
    write_raytrace(tmp_path / "rt.h5", tmp_path / "rt.csv", sweep)
    assert read_raytrace(tmp_path / "rt.h5")["e_abs_particle1"].iloc[0] == third  # exact float64
    with h5py.File(tmp_path / "rt.h5") as f:
        assert f["seconds"].attrs["unit"] == "s"
    assert "0.333333333333," in (tmp_path / "rt.csv").read_text()


# ------------------------------------------------------------- the model on a dense output grid

CONSTANT_ABSORPTION = (0.0, 1.0, np.full(2, 0.4), np.full(2, 0.4))


def test_output_grid_resolves_the_pulse_between_sparse_data_times(repo_root):
    from sintercal.engine import build_scene

    case = load_case(repo_root / "config/cases/pa12_e192.yaml")
    scene = build_scene(case, absorption=CONSTANT_ABSORPTION)
    t = scene.times_s
    # the 1 ms pulse heats the pair between the data's 1.43 ms and 16 ms points: drawn on > 10 times
    assert np.sum((t > 1.43e-3) & (t < 15.98e-3)) > 10
    # log-spaced over the run: 200 times over 5.4 decades are 6.4 % apart (beyond 100 steps, where
    # rounding to whole steps moves them by < 1 %)
    late = t[t >= 100 * scene.dt]
    assert np.max(late[1:] / late[:-1]) < 1.075
    sparse = build_scene(case.with_changes({"integration.output.dense_times": 0}),
                         absorption=CONSTANT_ABSORPTION).times_s
    assert len(t) >= len(sparse) + 150 and set(np.round(sparse / scene.dt)) <= set(np.round(t / scene.dt))


def test_dense_grid_leaves_the_curves_at_the_data_times_unchanged(repo_root):
    from sintercal.calibration import interpolate_curves
    from sintercal.engine import build_scene, simulate

    case = load_case(repo_root / "config/cases/ps_e19.yaml")
    values = {"fluidity": np.array([0.05, 5.0]), "stiffness": np.array([1e-4, 1e-3])}
    dense = simulate(build_scene(case, absorption=CONSTANT_ABSORPTION), values, fidelity="dynamic")
    sparse = simulate(build_scene(case.with_changes({"integration.output.dense_times": 0}),
                                  absorption=CONSTANT_ABSORPTION), values, fidelity="dynamic")
    assert len(dense.times_s) > len(sparse.times_s) + 150
    for times, _ in case.experiments[0].data.values():
        for curve in ("neck_ratio", "temperature_K"):
            a, b = (np.asarray(getattr(r, curve), float).reshape(2, -1, len(r.times_s)) for r in (dense, sparse))
            np.testing.assert_array_equal(interpolate_curves(dense.times_s, a, times),
                                          interpolate_curves(sparse.times_s, b, times))


# ------------------------------------------------------------- predictive table in degC, both grids


def _pooled_toy():
    """Two identical samples whose temperature rises linearly 53 -> 63 degC over 1 s (in K)."""
    from sintercal.calibration import Experiment

    sim_t = np.linspace(0.0, 2.0, 201)
    curve = 53.0 + 273.15 + 10.0 * np.minimum(sim_t, 1.0)
    data_t = np.array([0.0, 0.25, 0.5, 1.0])
    obs = Experiment("toy.temperature_K", data_t, ("temperature_K",), 53.0 + 273.15 + 10.0 * data_t + 0.5)
    pooled = {"weights": np.array([0.5, 0.5]), "best_index": 1,
              "curves": {obs.name: (sim_t, np.stack([curve, curve])[:, None, :])}}
    return [obs], pooled, sim_t


def test_predictive_table_is_in_degc_with_the_model_grid():
    from sintercal.predictive import case_predictive_table, case_rmse_table

    observations, pooled, sim_t = _pooled_toy()
    table = case_predictive_table(observations, pooled)
    assert set(table["unit"]) == {"degC"} and {"dataset", "grid"} <= set(table.columns)
    data, model = table[table["grid"] == "data"], table[table["grid"] == "model"]
    np.testing.assert_allclose(data["experiment"], [53.5, 56.0, 58.5, 63.5], rtol=1e-12)
    np.testing.assert_allclose(data["q50"], [53.0, 55.5, 58.0, 63.0], rtol=1e-12)
    # the model rows: the simulation's own times up to the last measured time, no measurement
    np.testing.assert_array_equal(model["time_s"], sim_t[sim_t <= 1.0])
    assert model["experiment"].isna().all()
    np.testing.assert_allclose(model["q95"], 53.0 + 10.0 * sim_t[sim_t <= 1.0], rtol=1e-12)
    rmse = case_rmse_table(table)
    assert rmse["unit"].tolist() == ["K"] and rmse["n_points"].tolist() == [4]
    assert rmse["rmse_q50"].iloc[0] == pytest.approx(0.5, rel=1e-9)


def test_predictive_table_names_the_best_samples_stage_at_each_time():
    from sintercal.engine.layout import REGIME_VISCOELASTIC, REGIME_VISCOUS
    from sintercal.predictive import case_predictive_table

    observations, pooled, sim_t = _pooled_toy()
    codes = np.where(sim_t < 0.5 - 1e-9, REGIME_VISCOELASTIC, REGIME_VISCOUS)
    table = case_predictive_table(observations, pooled, {"toy": (sim_t, codes)})
    data, model = table[table["grid"] == "data"], table[table["grid"] == "model"]
    # a measured time on an output row takes that row's stage; between rows, the earlier row's
    assert data["regime"].tolist() == ["visco-elastic", "visco-elastic", "viscous", "viscous"]
    expected = np.where(model["time_s"].to_numpy() < 0.5 - 1e-9, "visco-elastic", "viscous")
    assert model["regime"].tolist() == expected.tolist()


# ------------------------------------------------------------- figures


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions make, kept open instead of saved."""
    import matplotlib.pyplot as plt

    from sintercal.report import plots

    made = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: made.append(fig) or path)
    yield made
    for fig in made:
        plt.close(fig)


def _pulse_predictive():
    """A PA12-like record: a 1 ms pulse peaking at 1.4 ms, data at 0, 0.76, 1.43, 16 ms ... 0.6 s."""
    t = np.r_[0.0, np.geomspace(2e-5, 0.6, 200)]
    temp = 155.0 + 60.0 * (t / 1.4e-3) * np.exp(1.0 - t / 1.4e-3)
    data_t = np.array([0.0, 0.76e-3, 1.43e-3, 16e-3, 0.1, 0.3, 0.6])
    data_T = 155.0 + 60.0 * (data_t / 1.4e-3) * np.exp(1.0 - data_t / 1.4e-3)
    rows = [pd.DataFrame({"observable": "temperature", "time_s": t, "experiment": np.nan, "best": temp,
                          "q05": temp - 2, "q50": temp, "q95": temp + 2, "unit": "degC", "dataset": "pa",
                          "grid": "model"}),
            pd.DataFrame({"observable": "temperature", "time_s": data_t, "experiment": data_T, "best": data_T,
                          "q05": data_T - 2, "q50": data_T, "q95": data_T + 2, "unit": "degC",
                          "dataset": "pa", "grid": "data"})]
    neck_t = np.linspace(0.0, 5.0, 101)
    neck = 0.14 + 0.15 * neck_t
    rows.append(pd.DataFrame({"observable": "neck_ratio", "time_s": neck_t, "experiment": np.nan, "best": neck,
                              "q05": neck - 0.01, "q50": neck, "q95": neck + 0.01, "unit": "-",
                              "dataset": "pa", "grid": "model"}))
    rows.append(pd.DataFrame({"observable": "neck_ratio", "time_s": neck_t[::10], "experiment": neck[::10],
                              "best": neck[::10], "q05": neck[::10], "q50": neck[::10], "q95": neck[::10],
                              "unit": "-", "dataset": "pa", "grid": "data"}))
    return pd.concat(rows, ignore_index=True)


def test_predictive_plot_puts_one_observable_per_row_and_one_experiment_per_column(figures, tmp_path):
    """A joint case's panels: a row per observable across its experiments (the PS energies side
    by side), not one row of ten; an experiment without an observable leaves its panel out."""
    from sintercal.report.plots import plot_predictive, predictive_layout

    one = _pulse_predictive()
    assert predictive_layout(one) == {("pa", "neck_ratio"): (0, 0), ("pa", "temperature"): (0, 1)}
    joint = pd.concat([one.assign(dataset=name) for name in ("e19", "e21", "e23")], ignore_index=True)
    joint = joint[~((joint["dataset"] == "e21") & (joint["observable"] == "temperature"))]
    layout = predictive_layout(joint)
    assert layout == {("e19", "neck_ratio"): (0, 0), ("e21", "neck_ratio"): (0, 1),
                      ("e23", "neck_ratio"): (0, 2), ("e19", "temperature"): (1, 0),
                      ("e23", "temperature"): (1, 2)}
    plot_predictive(joint, tmp_path / "j.png")
    axes = figures[0].axes
    shown = [ax.get_title() for ax in axes if ax.get_visible()]
    assert shown == ["e19: neck_ratio", "e21: neck_ratio", "e23: neck_ratio", "e19: temperature",
                     "e23: temperature"]
    assert not axes[4].get_visible()  # e21 has no temperature
    width, height = figures[0].get_size_inches()
    assert width / height < 2.5  # three columns, two rows


def _corner_axes(fig, p):
    """A corner plot's axes by grid cell: ``[i][j]`` for j <= i; the upper triangle has none."""
    cells = {(ax.get_subplotspec().rowspan.start, ax.get_subplotspec().colspan.start): ax
             for ax in fig.axes}
    assert sorted(cells) == [(i, j) for i in range(p) for j in range(p) if j <= i]
    return [[cells.get((i, j)) for j in range(p)] for i in range(p)]


def _labels(ax, axis="x"):
    ax.figure.canvas.draw()
    ticks = ax.get_xticklabels() if axis == "x" else ax.get_yticklabels()
    return [t for t in ticks if t.get_text() and t.get_visible()
            and ax.get_xlim()[0] <= t.get_position()[0] <= ax.get_xlim()[1]]


def test_predictive_plot_draws_the_model_on_its_grid_with_a_clean_log_axis(figures, tmp_path):
    from sintercal.report.plots import needs_log_time, plot_predictive

    table = _pulse_predictive()
    plot_predictive(table, tmp_path / "p.png")
    neck_ax, temp_ax = figures[0].axes[:2]
    assert temp_ax.get_xscale() == "log" and neck_ax.get_xscale() == "linear"
    median = next(line for line in temp_ax.get_lines() if line.get_label() == "posterior median")
    assert len(median.get_xdata()) == 200 and np.all(median.get_xdata() > 0)  # dense grid, no t = 0
    texts = [t.get_text() for t in _labels(temp_ax)]
    assert texts and all("10^{" in s for s in texts), texts  # decades only: no "0" beside 10^-4
    assert temp_ax.get_ylabel() == "temperature [°C]" and neck_ax.get_ylabel() == "neck ratio a/R [-]"
    assert temp_ax.get_xlabel() == neck_ax.get_xlabel() == "time [s]"
    assert median.get_ydata().max() == pytest.approx(215.0, abs=0.5)
    # a table in K is shown in degC
    kelvin = table.copy()
    hot = kelvin["observable"] == "temperature"
    kelvin.loc[hot, ["experiment", "best", "q05", "q50", "q95"]] += 273.15
    kelvin.loc[hot, "unit"] = "K"
    plot_predictive(kelvin, tmp_path / "k.png")
    again = next(line for line in figures[1].axes[1].get_lines() if line.get_label() == "posterior median")
    np.testing.assert_allclose(again.get_ydata(), median.get_ydata(), rtol=1e-12)
    # the best sample's stages: one strip span per run of equal stage, one legend entry each
    staged = table.copy()
    staged["regime"] = np.where(staged["time_s"] < 1.0, "visco-elastic", "viscous")
    plot_predictive(staged, tmp_path / "s.png")
    neck_staged = figures[2].axes[0]
    strips = [c for c in neck_staged.collections if c.get_label().startswith("stage: ")]
    assert [c.get_label() for c in strips] == ["stage: visco-elastic (best sample)",
                                               "stage: viscous (best sample)"]
    # a slow rise (PS: peak at the end of a 0.8 s pulse of a 2.5 s record) stays on a linear axis
    t = np.linspace(0, 2.5, 300)
    assert not needs_log_time(t, np.where(t < 0.8, t, 0.8 * np.exp(-(t - 0.8))))
    assert needs_log_time(t, np.exp(-t / 0.01) * t)


def test_summary_shows_temperatures(figures, tmp_path):
    from sintercal.report.plots import plot_summary

    post = pd.DataFrame({"parameter": ["fluidity"], "lower": [1e-3], "upper": [200.0], "scale": ["log"],
                         "q05": [0.01], "q50": [0.1], "q95": [1.0], "best": [0.1]})
    plot_summary({"a": post, "b": post}, {"a": _pulse_predictive(), "b": _pulse_predictive()},
                 tmp_path / "s.png")
    labels = [ax.get_ylabel() for ax in figures[0].axes]
    assert labels.count("temperature [°C]") == 2 and labels.count("neck ratio a/R [-]") == 2


def test_summary_of_many_cases_shows_each_series_fit_as_a_bar(figures, tmp_path):
    """Above SUMMARY_MAX_CURVES series the page draws one bar per series, not one panel per curve:
    the bar is the posterior median's RMSE against the points, red where fewer points lie inside
    the band than a 90 % band lets pass, and the page does not grow with the curves."""
    from matplotlib.colors import to_rgb

    from sintercal.report.plots import SUMMARY_MAX_CURVES, plot_summary

    post = pd.DataFrame({"parameter": ["fluidity"], "lower": [1e-3], "upper": [200.0], "scale": ["log"],
                         "q05": [0.01], "q50": [0.1], "q95": [1.0], "best": [0.1]})
    n_cases = SUMMARY_MAX_CURVES  # two series each: twice the limit
    predictives = {}
    for k in range(n_cases):
        table = _pulse_predictive()
        data = (table["observable"] == "neck_ratio") & (table["grid"] == "data")
        # the median misses the 11 neck points by k * 0.001 (RMSE exactly that); the band of a
        # new measurement (+-0.0055) holds them up to k = 5
        table.loc[data, "q50"] += 0.001 * k
        table.loc[data, "q05_measured"] = table.loc[data, "q50"] - 0.0055
        table.loc[data, "q95_measured"] = table.loc[data, "q50"] + 0.0055
        predictives[f"case{k:02d}"] = table
    plot_summary({c: post for c in predictives}, predictives, tmp_path / "s.png")
    fig = figures[0]
    neck = next(ax for ax in fig.axes if ax.get_xlabel().startswith("neck ratio a/R: RMSE"))
    labels = [t.get_text() for t in neck.get_yticklabels()]
    assert labels == [f"case{k:02d}: pa" for k in range(n_cases)][::-1]  # case: dataset, the first on top
    bars = sorted(neck.patches, key=lambda b: b.get_y())[::-1]
    np.testing.assert_allclose([b.get_width() for b in bars], 0.001 * np.arange(n_cases), atol=1e-12)
    red = [b.get_facecolor()[:3] == to_rgb("C3") for b in bars]
    assert red == [k > 5 for k in range(n_cases)]
    assert not any(ax.get_ylabel() == "neck ratio a/R [-]" for ax in fig.axes)  # no curve panels
    assert fig.get_figheight() < 0.5 * (2.9 * n_cases * 2 / 4)  # the curves' page would be twice as tall


def _iterations(mean, std, q05, q50, q95):
    n = len(mean)
    return pd.DataFrame({"iteration": np.arange(n), "sigma": np.geomspace(1.0, 0.1, n),
                         "ess_per_iteration_n": np.full(n, 0.3), "ess_pooled": np.full(n, 9.0),
                         "ess_target": np.full(n, 0.3), "mean_fluidity": mean, "std_fluidity": std,
                         "q05_fluidity": q05, "q50_fluidity": q50, "q95_fluidity": q95})


def _prediction_rows(dataset, shift):
    t = np.linspace(0.0, 10.0, 50)
    q50 = 0.2 + shift + 0.05 * t
    return pd.DataFrame({"observable": "neck_ratio", "dataset": dataset, "time_s": t, "q50": q50,
                         "q05": q50 - 0.02, "q95": q50 + 0.02, "q05_measured": q50 - 0.05,
                         "q95_measured": q50 + 0.05, "unit": "-"})


@pytest.mark.parametrize("datasets", [["r40"], ["r40", "r50"]])
def test_prediction_legend_swatches_look_like_the_bands_drawn(figures, tmp_path, datasets):
    from matplotlib.colors import to_rgba

    from sintercal.report.plots import plot_predictions

    table = pd.concat([_prediction_rows(d, 0.1 * k) for k, d in enumerate(datasets)], ignore_index=True)
    plot_predictions(table, tmp_path / "p.png")
    fig = figures[0]
    ax = fig.axes[0]
    bands = [c.get_facecolor()[0] for c in ax.collections]  # per pair: measurement band, model band
    swatches = dict(zip((t.get_text() for t in fig.legends[0].get_texts()), fig.legends[0].legend_handles))
    model = swatches["model 5–95 % (parameters, spread between pairs)"].get_facecolor()
    measured = swatches["a new measurement 5–95 %"].get_facecolor()
    assert model[3] == pytest.approx(bands[1][3]) and measured[3] == pytest.approx(bands[0][3])
    if len(datasets) == 1:  # the one pair's colour, as drawn
        np.testing.assert_allclose(model, bands[1], atol=1e-9)
        np.testing.assert_allclose(measured, bands[0], atol=1e-9)
    else:  # a neutral shade that is none of the pairs' colours
        assert all(not np.allclose(model[:3], b[:3]) for b in bands)
        np.testing.assert_allclose(model[:3], to_rgba("0.5")[:3])


def test_iterations_plot_never_draws_a_log_scale_parameter_negative(figures, tmp_path):
    from sintercal.report.plots import plot_iterations

    # a log-uniform posterior over [1e-3, 200]: mean 17, std 38 -> mean - std < 0
    it = _iterations([17.0, 9.0, 3.0], [38.0, 20.0, 6.0], [2e-3, 5e-3, 0.05], [0.3, 0.5, 0.8], [100.0, 50.0, 15.0])
    plot_iterations(it, ["fluidity"], tmp_path / "i.png", log_scale=["fluidity"])
    ax = figures[0].axes[3]
    assert ax.get_yscale() == "log" and ax.get_ylim()[0] > 0
    assert "[1/(Pa s)]" in ax.get_ylabel()
    bars = [c for c in ax.collections]
    segments = np.concatenate([np.asarray(s) for c in bars for s in c.get_segments()])
    assert segments[:, 1].min() == pytest.approx(2e-3) and segments[:, 1].max() == pytest.approx(100.0)
    plot_iterations(it, ["fluidity"], tmp_path / "i.png")  # scale not given: the range spans 4.7 decades
    assert figures[1].axes[3].get_yscale() == "log"


def test_a_long_run_draws_each_parameter_as_a_band_not_bars(figures, tmp_path):
    """Beyond 30 iterations the 5-95 % bars of a parameter merge into a block: a band between the
    same quantiles, with the median line, is drawn instead."""
    from sintercal.report.plots import MANY_ITERATIONS, plot_iterations

    n = MANY_ITERATIONS + 70
    lo, hi = np.linspace(1.0, 4.0, n), np.linspace(9.0, 5.0, n)
    it = _iterations(np.full(n, 5.0), np.ones(n), lo, 0.5 * (lo + hi), hi)
    plot_iterations(it, ["fluidity"], tmp_path / "i.png", log_scale=[])
    ax = figures[0].axes[3]
    (band,) = ax.collections
    vertices = band.get_paths()[0].vertices
    assert vertices[:, 1].min() == pytest.approx(1.0) and vertices[:, 1].max() == pytest.approx(9.0)
    median = next(line for line in ax.get_lines() if line.get_label() == "median")
    np.testing.assert_allclose(median.get_ydata(), 0.5 * (lo + hi))


def test_corner_plot_has_units_and_ticks_that_do_not_overlap(figures, tmp_path):
    from sintercal.report.plots import plot_corner

    rng = np.random.default_rng(0)
    n = 300
    samples = pd.DataFrame({"fluidity_e19": np.exp(rng.uniform(np.log(1e-3), np.log(200.0), n)),
                            "surface_tension": rng.uniform(0.0123456, 0.0612345, n),
                            "convection": rng.uniform(100.0, 1000.0, n),
                            "posterior_weight": rng.uniform(0, 1, n)})
    plot_corner(samples, ["fluidity_e19", "surface_tension", "convection"], tmp_path / "c.png",
                log_scale=["fluidity_e19"])
    fig = figures[0]
    axes = _corner_axes(fig, 3)
    assert axes[2][0].get_xlabel() == "fluidity_e19 [1/(Pa s)]"
    assert axes[2][1].get_xlabel() == "surface_tension [N/m]"
    assert axes[1][0].get_ylabel() == "surface_tension [N/m]"
    assert axes[2][2].get_xlabel() == "convection [W/(m^2 K)]"
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = sorted((b.x0, b.x1) for ax in axes[2] for t in _labels(ax)
                   for b in [t.get_window_extent(renderer)])
    assert len(boxes) >= 6
    assert all(a[1] <= b[0] + 0.5 for a, b in zip(boxes, boxes[1:])), boxes


def test_a_tight_laid_figure_is_saved_with_one_draw_and_the_same_pixels(tmp_path):
    """tight_layout() leaves a placeholder layout engine behind, for which savefig would draw the
    whole figure once more before rendering; the figures drop it: one draw, the same image."""
    import matplotlib.pyplot as plt
    from matplotlib.image import imread

    from sintercal.report.plots import _save

    def tight_figure():
        fig, axes = plt.subplots(2, 3, figsize=(6, 4))
        for k, ax in enumerate(axes.ravel()):
            ax.plot(np.arange(10.0), np.arange(10.0) ** k)
            ax.set_yscale("log" if k % 2 else "linear")
            ax.set_xlabel(f"x{k} [s]")
            ax.set_ylabel(f"y{k} [m]")
        fig.tight_layout()
        draws = []
        fig.canvas.mpl_connect("draw_event", lambda event: draws.append(event))
        return fig, draws

    fig, _ = tight_figure()
    fig.savefig(tmp_path / "kept.png", dpi=110)  # the placeholder kept (two draws)
    plt.close(fig)
    fig, draws = tight_figure()
    _save(fig, tmp_path / "dropped.png")
    assert len(draws) == 1
    assert np.array_equal(imread(tmp_path / "kept.png"), imread(tmp_path / "dropped.png"))


def test_thinning_by_weight_keeps_the_weighted_distribution_and_every_heavy_sample():
    """60 000 samples of a box weighted by a narrow Gaussian (the pooled cases' 57 200): 5000
    drawn carry the weighted mean and spread of all to 1 %, their tails' shares of the weight to 0.3 %;
    every sample above the threshold is kept with its own weight; a small set is left as it is."""
    from scipy import stats

    from sintercal.report.plots import thin_by_weight

    rng = np.random.default_rng(3)
    x = rng.uniform(-5.0, 5.0, 60_000)
    w = stats.norm.pdf(x, 0.7, 0.25)
    w[::7] = 0.0  # weightless samples are dropped
    w[5] = 1e-320  # a subnormal weight (a pooled run's far tail) bounds the search from below
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        index, kept = thin_by_weight(w, 5000)
    assert 4990 <= index.size <= 5001
    assert np.all(np.diff(index) > 0)
    c = kept.min()
    heavy = np.flatnonzero(w >= c)
    assert 100 < heavy.size < 4000 and set(heavy) <= set(index)
    np.testing.assert_array_equal(kept[np.isin(index, heavy)], w[heavy])
    assert np.all(w[index] > 0)
    assert abs(kept.sum() - w.sum()) <= c  # the weight, to one threshold weight
    xs = x[index]
    mean_all, mean_kept = np.average(x, weights=w), np.average(xs, weights=kept)
    sd_all = np.sqrt(np.average((x - mean_all) ** 2, weights=w))
    sd_kept = np.sqrt(np.average((xs - mean_kept) ** 2, weights=kept))
    assert abs(mean_kept - mean_all) < 0.01 * sd_all
    assert abs(sd_kept / sd_all - 1.0) < 0.01
    for edge in (0.0, 1.2, 1.5):  # the tails' shares of the weight
        share_all = w[x > edge].sum() / w.sum()
        share_kept = kept[xs > edge].sum() / kept.sum()
        assert abs(share_kept - share_all) < 0.003
    flat = np.ones(60_000)  # every sample light: one in twelve, each of its own weight
    index, kept = thin_by_weight(flat, 5000)
    assert index.size == 5000 and np.all(kept == 12.0) and np.all(np.diff(index) == 12)
    index, kept = thin_by_weight(np.zeros(6000), 5000)  # every sample failed: all drawn
    assert index.size == 6000 and not kept.any()
    few = rng.uniform(0, 1, 300)
    index, kept = thin_by_weight(few, 5000)
    np.testing.assert_array_equal(index, np.arange(300))
    np.testing.assert_array_equal(kept, few)


def test_corner_plot_of_many_samples_draws_the_thinned_set_and_says_so(figures, tmp_path):
    from sintercal.report.plots import CORNER_MAX_POINTS, plot_corner

    rng = np.random.default_rng(4)
    n = 3 * CORNER_MAX_POINTS
    samples = pd.DataFrame({"convection": rng.uniform(100.0, 1000.0, n),
                            "emissivity": rng.uniform(0.1, 1.0, n)})
    samples["weight"] = np.exp(-0.5 * ((samples["convection"] - 400.0) / 60.0) ** 2)
    plot_corner(samples, ["convection", "emissivity"], tmp_path / "c.png", weight_column="weight")
    fig = figures[0]
    axes = _corner_axes(fig, 2)
    (points,) = axes[1][0].collections
    drawn = len(points.get_offsets())
    assert drawn <= CORNER_MAX_POINTS + 1
    assert points.get_array().max() == pytest.approx(samples["weight"].max())
    (note,) = fig.texts
    assert note.get_text().startswith(f"scatter: {drawn} of {n} samples, the lighter thinned")
    hist = axes[0][0]
    assert sum(p.get_height() for p in hist.patches) == pytest.approx(
        samples["weight"][(samples["convection"] >= hist.get_xlim()[0])].sum(), rel=0.02)
    # fewer weighted samples than the limit: only the weightless are left out, and it says so
    samples["weight"] = np.where(np.arange(n) % 4 == 0, samples["weight"], 0.0)
    plot_corner(samples, ["convection", "emissivity"], tmp_path / "d.png", weight_column="weight")
    (points,) = _corner_axes(figures[1], 2)[1][0].collections
    assert len(points.get_offsets()) == np.count_nonzero(samples["weight"] > 0)
    (note,) = figures[1].texts
    assert note.get_text().startswith(f"scatter: {n // 4} of {n} samples, those of zero weight left out")


def test_corner_and_summary_show_the_posterior_in_units_with_the_box_marked(figures, tmp_path):
    """A posterior 120-160 in a box 100-1000: the histogram spans the posterior, not the box, and
    names the box; summary.png draws each parameter in its unit, not as a box fraction."""
    from sintercal.report.plots import plot_corner, plot_summary

    rng = np.random.default_rng(1)
    x = np.r_[rng.uniform(120.0, 160.0, 400), rng.uniform(100.0, 1000.0, 100)]
    w = np.r_[np.ones(400), np.zeros(100)]  # the box's samples carry no weight
    samples = pd.DataFrame({"convection": x, "emissivity": rng.uniform(0.1, 1.0, 500), "weight": w})
    plot_corner(samples, ["convection", "emissivity"], tmp_path / "c.png", weight_column="weight",
                bounds={"convection": (100.0, 1000.0), "emissivity": (0.1, 1.0)})
    hist = _corner_axes(figures[0], 2)[0][0]
    lo, hi = hist.get_xlim()
    assert 110.0 < lo < 122.0 and 158.0 < hi < 170.0  # the 99 % interval widened by 10 %
    assert hist.get_title() == "box 100 – 1e+03"
    assert [line.get_xdata()[0] for line in hist.get_lines()] == []  # no bound in view

    post = pd.DataFrame({"parameter": ["convection", "fluidity"], "unit": ["W/(m^2 K)", "1/(Pa s)"],
                         "lower": [100.0, 1e-3], "upper": [1000.0, 200.0],
                         "scale": ["linear", "log"], "q05": [120.0, 0.01], "q50": [140.0, 0.1],
                         "q95": [160.0, 1.0], "best": [141.0, 0.1]})
    plot_summary({"a": post}, {"a": _pulse_predictive()}, tmp_path / "s.png")
    by_title = {ax.get_title().split("\n")[0]: ax for ax in figures[1].axes if ax.get_title()}
    conv, flu = by_title["convection [W/(m^2 K)]"], by_title["fluidity [1/(Pa s)]"]
    assert conv.get_yscale() == "linear" and 100.0 < conv.get_ylim()[0] < 120.0 < 160.0 < conv.get_ylim()[1] < 200.0
    assert flu.get_yscale() == "log" and 1e-3 < flu.get_ylim()[0] < 0.01 and 1.0 < flu.get_ylim()[1] < 200.0
    assert "box 0.001 – 2e+02" in flu.get_title()


def test_parameters_vs_energy_labels_carry_no_offset_text_onto_the_titles(figures, tmp_path):
    """A stiffness near 6e-5 N/m on a linear axis got matplotlib's offset text ("1e-5") printed
    over its panel's title; the panels label their values in full, with three significant digits,
    as the corner and summary plots do, and a log axis by its decades."""
    from sintercal.report.plots import plot_parameters_vs_energy

    rows = []
    for e, k1, c1 in ((19.0, 5.8e-5, 0.07), (23.0, 6.0e-5, 20.0), (27.0, 6.3e-5, 290.0)):
        for name, unit, value in (("stiffness", "N/m", k1), ("fluidity", "1/(Pa s)", c1)):
            rows.append({"material": "ps", "case": f"ps_e{e:.0f}", "kind": "per_energy", "parameter": name,
                         "unit": unit, "energy_uJ": e, "q05": 0.9 * value, "q50": value, "q95": 1.1 * value})
    plot_parameters_vs_energy(pd.DataFrame(rows), tmp_path / "e.png")
    (fig,) = figures
    fig.canvas.draw()
    stiffness, fluidity = [ax for ax in fig.axes if ax.get_visible()][:2]
    assert stiffness.get_title().startswith("ps: stiffness") and stiffness.get_yscale() == "linear"
    assert stiffness.yaxis.get_offset_text().get_text() == ""
    labels = [t.get_text() for t in stiffness.get_yticklabels() if t.get_text()]
    assert labels and all("e-05" in t for t in labels), labels
    assert fluidity.get_yscale() == "log" and fluidity.yaxis.get_offset_text().get_text() == ""
