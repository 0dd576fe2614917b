"""Outputs drawn from the posterior: hold-out cases (``extends`` + ``holdout``) and their
prediction, the absorbed-energy table, and the model comparison across cases."""

import shutil
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import yaml

from sintercal.comparison import model_comparison_table
from sintercal.config import load_case
from sintercal.errors import ConfigError
from sintercal.predictive import energy_table, holdout_case, holdout_table, posterior_runs
from sintercal.problem import BatchModel, scenes, simulate_samples

ENERGIES = (19, 21, 23, 25, 27)
#: absorbed fractions 0.3 and 0.3 at every overlap (r0 = 0, dr = 1: a two-point table)
CONSTANT_ABSORPTION = (0.0, 1.0, np.full(2, 0.3), np.full(2, 0.3))


@pytest.fixture
def project(repo_root, tmp_path):
    """A writable copy of config/ and data/experimental/; returns its cases folder."""
    shutil.copytree(repo_root / "config", tmp_path / "config")
    shutil.copytree(repo_root / "data/experimental", tmp_path / "data/experimental")
    return tmp_path / "config/cases"


@pytest.mark.parametrize("energy", ENERGIES)
def test_shipped_holdouts_calibrate_on_the_other_four_energies(repo_root, energy):
    case = load_case(repo_root / f"config/cases/ps_joint_kinetic_without_e{energy}.yaml")
    base = load_case(repo_root / "config/cases/ps_joint_kinetic.yaml")
    assert [e.name for e in case.experiments] == [f"ps_e{e}" for e in ENERGIES if e != energy]
    held = case.holdout_experiment
    assert held.name == f"ps_e{energy}" and held.scene.laser_energy_J == pytest.approx(energy * 1e-6)
    # everything but the experiments is the base case's (the file replaces name, description, holdout)
    for key in ("parameters", "scene", "contact", "fixed", "integration", "material"):
        assert getattr(case, key) == getattr(base, key), key
    np.testing.assert_array_equal(held.data["neck_ratio"][1], base.experiment(held.name).data["neck_ratio"][1])
    assert case.source_files[1].endswith("ps_joint_kinetic.yaml")
    assert holdout_case(case).experiments == (held,)


def _write(path, doc):
    path.write_text(yaml.safe_dump(doc))
    return path


def _refusal(project, name, doc) -> str:
    """The message of the ConfigError that loading ``doc`` as case ``name`` raises; it names the file."""
    from sintercal.problem import observations_from_case

    path = _write(project / f"{name}.yaml", {**doc, "name": name})
    with pytest.raises(ConfigError) as err:
        observations_from_case(load_case(path))
    text = str(err.value)
    assert str(path) in text
    return text


@pytest.mark.parametrize("doc, key, fragment", [
    ({"holdout": "ps_e99"}, "holdout", "unknown experiment"),
    ({"extends": "nowhere.yaml"}, "extends", "not found"),
    ({"extends": "ps_joint_kinetic.txt"}, "extends", ".yaml"),
])
def test_bad_holdout_files_name_file_and_key(project, doc, key, fragment):
    derived = {"extends": "ps_joint_kinetic.yaml", "name": "derived", **doc}
    path = _write(project / "derived.yaml", derived)
    with pytest.raises(ConfigError) as err:
        load_case(path)
    assert str(path) in str(err.value) and key in str(err.value) and fragment in str(err.value)


def test_extends_cycle_and_own_parameter_are_refused(project):
    _write(project / "a.yaml", {"extends": "b.yaml", "name": "a"})
    _write(project / "b.yaml", {"extends": "a.yaml", "name": "b"})
    with pytest.raises(ConfigError, match="cycle"):
        load_case(project / "a.yaml")
    joint = yaml.safe_load((project / "ps_joint.yaml").read_text())  # the paper model: C1 per energy
    own = next(p for p in joint["parameters"] if p.get("experiments") == ["ps_e23"])
    path = _write(project / "paper_without_e23.yaml",
                  {"extends": "ps_joint.yaml", "name": "paper_without_e23", "holdout": "ps_e23"})
    with pytest.raises(ConfigError, match="shared parameters only") as err:
        load_case(path)
    assert f"parameters.{joint['parameters'].index(own)}.experiments" in str(err.value)


def test_an_extended_case_in_another_folder_keeps_its_data_paths(project, tmp_path):
    elsewhere = tmp_path / "elsewhere" / "cases"
    elsewhere.mkdir(parents=True)
    shutil.copytree(project.parent / "materials", elsewhere.parent / "materials")
    path = _write(elsewhere / "far.yaml", {"extends": "../../config/cases/ps_joint_kinetic.yaml",
                                           "name": "far", "holdout": "ps_e19"})
    case = load_case(path)
    assert case.holdout_experiment.neck_ratio == str(project.parents[1] / "data/experimental/ps_e19_neck.csv")


def _ungrouped(case):
    """The case with every series' noise its own (no ``group``): a new series' sigma is then known
    only from its noise model before data."""
    for exp in (*case.experiments, case.holdout_experiment):
        noise = {k: {s: v for s, v in spec.items() if s not in ("group", "one_curve")}
                 for k, spec in exp.noise.items()}
        case = case.with_experiment(replace(exp, noise=noise))
    return case


def test_holdout_prediction_of_a_twin_is_the_truth(repo_root):
    """Posterior draws all at the truth: the band collapses onto the truth's simulation, so the
    hold-out prediction of synthetic data made with that truth has RMSE ~0 and covers every point."""
    case = _ungrouped(load_case(repo_root / "config/cases/ps_joint_kinetic_without_e23.yaml"))
    truth = np.array([[1e13, 10.0, 700.0, 2e-5, 1e7]])  # eta_g, gain, h, l, H: sinters 0.146 -> 0.48
    held = holdout_case(case)
    run = simulate_samples(held, truth, scenes(held, CONSTANT_ABSORPTION))["ps_e23"]
    times = case.holdout_experiment.data["neck_ratio"][0]
    twin = np.interp(times, run["times_s"], run["neck_ratio"][0])
    case = case.with_experiment(case.holdout_experiment.with_series("neck_ratio", times, twin))
    theta = np.repeat(truth, 5, axis=0)
    table = holdout_table(case, theta, np.full(5, 0.2), np.zeros(5), CONSTANT_ABSORPTION, seed=3)
    neck = table[(table["observable"] == "neck_ratio") & (table["grid"] == "data")]
    assert (table["holdout"] == "ps_e23").all() and np.allclose(table["energy_uJ"], 23.0, rtol=1e-12)
    assert table["n_draws"].iloc[0] == 5
    np.testing.assert_allclose(neck["q50"], twin, atol=1e-9)
    np.testing.assert_allclose(neck["q05"], neck["q95"], atol=1e-9)
    assert twin[-1] > twin[0] + 0.05  # the truth sinters: the comparison is not of constants
    assert set(table["regime"]) == {"visco-elastic"}  # the staged law below a/R = 1.14
    # the band of a new measurement: the truth plus the noise model before the data, here sigma^2 ~
    # InvGamma(1, 1 * 0.01^2), i.e. Student-t with 2 degrees of freedom and scale 0.01: its 5-95 %
    # quantiles are -+ 2.9200 * 0.01 (the Monte-Carlo error of 125 000 draws: ~1 %)
    half = 0.5 * (neck["q95_measured"] - neck["q05_measured"]).to_numpy()
    np.testing.assert_allclose(half, 0.029200, rtol=0.06)
    np.testing.assert_allclose(0.5 * (neck["q95_measured"] + neck["q05_measured"]), twin, atol=2e-3)
    assert table.loc[table["grid"] == "model", "q05_measured"].isna().all()
    # the twin is the median itself: no draw of the band misses by less (quantile 0). A draw is
    # a whole new curve: sigma^2 = 0.01^2 / E, E ~ Exp(1), times AR(1) noise at a correlation time
    # from the case's grid (uniform: no data on it), so its RMSE over the n = 39 points spreads
    # wider than the F(n, 2) law of independent noise; against the band's RMS 2.9200 x 0.01 / 1.6449
    from scipy import stats

    from sintercal.calibration.noise import correlate

    every = table[table["observable"] == "neck_ratio"]
    assert (every["rmse_quantile"] == 0.0).all() and len(neck) == 39
    band_rms = stats.t.ppf(0.95, 2) * 0.01 / 1.6448536269514722
    rng = np.random.default_rng(11)
    grid = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
    pick = rng.integers(len(grid), size=60_000)
    unit = np.vstack([correlate(rng.standard_normal(((pick == g).sum(), 39)), times, "ar1", tau)
                      for g, tau in enumerate(grid)])
    sigma = 0.01 / np.sqrt(rng.exponential(size=len(unit)))
    rmse = sigma * np.sqrt(np.mean(unit ** 2, axis=1))
    want = np.quantile(rmse, [0.05, 0.95]) / band_rms
    np.testing.assert_allclose(every[["rmse_ratio_q05", "rmse_ratio_q95"]].iloc[0], want, rtol=0.06)
    white = 0.01 * np.sqrt(stats.f.ppf([0.05, 0.95], 39, 2)) / band_rms
    assert want[0] < 0.8 * white[0]  # correlation widens the range, measurably


def test_a_holdout_missing_beyond_its_band_is_reported(repo_root):
    """The twin of the test above shifted by 0.3 (thirty times the prior's sigma scale): a draw of
    the band misses by as much only where its sigma exceeds about 0.3, sigma^2 = 0.01^2 / E with
    E ~ Exp(1) below 0.0011 (0.11 % of the draws), so it is reported as too narrow a band; the
    unshifted twin (the median itself) is not."""
    from sintercal.predictive import bands_too_narrow

    case = _ungrouped(load_case(repo_root / "config/cases/ps_joint_kinetic_without_e23.yaml"))
    truth = np.array([[1e13, 10.0, 700.0, 2e-5, 1e7]])
    held = holdout_case(case)
    run = simulate_samples(held, truth, scenes(held, CONSTANT_ABSORPTION))["ps_e23"]
    times = case.holdout_experiment.data["neck_ratio"][0]
    twin = np.interp(times, run["times_s"], run["neck_ratio"][0])
    found = {}
    for shift in (0.0, 0.3):
        shifted = case.with_experiment(case.holdout_experiment.with_series("neck_ratio", times, twin + shift))
        table = holdout_table(shifted, np.repeat(truth, 5, axis=0), np.full(5, 0.2), np.zeros(5),
                              CONSTANT_ABSORPTION, seed=3)
        found[shift] = bands_too_narrow(table)
    assert "ps_e23.neck_ratio" not in found[0.0]
    assert found[0.3]["ps_e23.neck_ratio"] == pytest.approx(1.0 - 0.0011, abs=0.001)


def test_holdout_band_takes_sigma_learned_from_its_noise_group(repo_root):
    """The shipped cases share one neck sigma (and one temperature sigma) across energies. Twin
    data for the four calibrated energies, offset from the truth by a known residual pattern, fix
    the group's sums of squares S over its n points; at the truth the held-out measurement is then
    Student-t with 2a + n degrees of freedom and scale sqrt((a scale^2 + S/2) / (a + n/2)), and the
    band's half-width is its 95 % quantile."""
    from scipy import stats

    case = load_case(repo_root / "config/cases/ps_joint_kinetic_without_e23.yaml")
    truth = np.array([[1e13, 10.0, 700.0, 2e-5, 1e7]])
    twin_case = replace(case, experiments=(*case.experiments, case.holdout_experiment))
    runs = simulate_samples(twin_case, truth, scenes(twin_case, CONSTANT_ABSORPTION))
    s_neck = n_neck = 0.0
    for exp in case.experiments:
        run = runs[exp.name]
        t, _ = exp.data["neck_ratio"]
        offset = 0.02 * np.where(np.arange(t.size) % 2, 1.0, -1.0)  # independent series: S = sum offset^2
        exp = exp.with_series("neck_ratio", t, np.interp(t, run["times_s"], run["neck_ratio"][0]) + offset)
        s_neck += float(np.sum(offset ** 2))
        n_neck += t.size
        tt, _ = exp.data["temperature"]
        exp = exp.with_series("temperature", tt, np.interp(tt, run["times_s"], run["pair_temperature_K"][0]) - 273.15)
        case = case.with_experiment(exp)
    theta = np.repeat(truth, 5, axis=0)
    table = holdout_table(case, theta, np.full(5, 0.2), np.zeros(5), CONSTANT_ABSORPTION, seed=3)
    neck = table[(table["observable"] == "neck_ratio") & (table["grid"] == "data")]
    a, b = 1.0, 0.01 ** 2
    want = stats.t.ppf(0.95, 2 * a + n_neck) * np.sqrt((b + 0.5 * s_neck) / (a + 0.5 * n_neck))
    assert want == pytest.approx(0.0331, abs=5e-4)  # about 1.66 x 0.02: the learned sigma, not the prior
    half = 0.5 * (neck["q95_measured"] - neck["q05_measured"]).to_numpy()
    np.testing.assert_allclose(half, want, rtol=0.03)
    # the temperature twin has no offset (S = 0): the prior's scale 1.5 K shrunk by the n = 141
    # points of the one temperature curve the group counts (one_curve: its first calibrated
    # member), 0.3 K instead of the prior's own t_2 band 2.92 x 1.5 K
    temp = table[(table["observable"] == "temperature") & (table["grid"] == "data")]
    n_temp = case.experiments[0].data["temperature"][0].size
    assert n_temp == 141
    want_t = stats.t.ppf(0.95, 2 * a + n_temp) * np.sqrt(1.5 ** 2 / (a + 0.5 * n_temp))
    np.testing.assert_allclose(0.5 * (temp["q95_measured"] - temp["q05_measured"]), want_t, rtol=0.03)


def test_posterior_predictive_band_of_a_calibrated_series_is_student_t():
    """All posterior draws at one curve x, the data x + a known residual pattern r: a new
    measurement of each series is Student-t with 2a + n degrees of freedom and scale
    sqrt((a scale^2 + S/2) / (a + n/2)), S = sum r^2 -- per series, or over a group's members."""
    from scipy import stats

    from sintercal.calibration import Experiment, Observations
    from sintercal.calibration.summary import predictive_table
    from sintercal.predictive import add_measurement_band, noise_sums

    t1, t2 = np.linspace(0.1, 1.0, 30), np.linspace(0.1, 2.0, 50)
    x1, x2 = 0.2 + 0.1 * t1, 0.3 + 0.05 * t2
    r1, r2 = 0.01 * np.where(np.arange(30) % 2, 1.0, -1.0), 0.03 * np.where(np.arange(50) % 2, 1.0, -1.0)
    curves = {"a.neck_ratio": (t1, np.repeat(x1[None, None], 8, axis=0)),
              "b.neck_ratio": (t2, np.repeat(x2[None, None], 8, axis=0))}
    pool = {"weights": np.full(8, 1 / 8), "best_index": 0, "curves": curves}

    def band(group):
        obs = Observations([Experiment(name, t, ("neck_ratio",), x + r,
                                       noise={"scale": 0.01, "shape": 1.0, "group": group})
                            for name, t, x, r in (("a.neck_ratio", t1, x1, r1), ("b.neck_ratio", t2, x2, r2))])
        table = predictive_table(obs, pool)
        add_measurement_band(table, obs, curves, np.repeat(np.arange(8), 50), np.random.default_rng(4),
                             noise_sums(obs, curves))
        data = table[table["grid"] == "data"]
        return {name: 0.5 * (g["q95_measured"] - g["q05_measured"]).to_numpy() for name, g in data.groupby("series")}

    def half_width(s, n, a=1.0, b=1e-4):
        return stats.t.ppf(0.95, 2 * a + n) * np.sqrt((b + 0.5 * s) / (a + 0.5 * n))

    own = band(None)
    np.testing.assert_allclose(own["a.neck_ratio"], half_width(30 * 1e-4, 30), rtol=0.03)
    np.testing.assert_allclose(own["b.neck_ratio"], half_width(50 * 9e-4, 50), rtol=0.03)
    shared = band("neck")
    for name in shared:  # one sigma for both: the pooled misfit
        np.testing.assert_allclose(shared[name], half_width(30 * 1e-4 + 50 * 9e-4, 80), rtol=0.03)


def test_a_new_measurement_of_a_correlated_series_is_drawn_correlated():
    """The band of a new measurement is the marginal per point, the same whatever the
    correlation (same draws); the whole new measurements it returns carry the series' AR(1)
    correlation, so that the miss of a curve whose noise is correlated falls uniformly among
    theirs, which independent draws would put at the ends."""
    from scipy import stats

    from sintercal.calibration import Experiment, Observations
    from sintercal.calibration.noise import correlate
    from sintercal.calibration.summary import predictive_table
    from sintercal.comparison import miss_calibration
    from sintercal.predictive import add_measurement_band

    t = np.linspace(0.05, 4.0, 80)
    x = 0.2 + 0.1 * t
    curves = {"a.neck_ratio": (t, np.repeat(x[None, None], 4, axis=0))}
    pool = {"weights": np.full(4, 1 / 4), "best_index": 0, "curves": curves}

    def measured(correlation):
        noise = {"kind": "fixed", "sigma": 0.01, "correlation": correlation}
        if correlation != "none":
            noise["correlation_time_s"] = 0.5
        obs = Observations([Experiment("a.neck_ratio", t, ("neck_ratio",), x, noise=noise)])
        table = predictive_table(obs, pool)
        draws = add_measurement_band(table, obs, curves, np.repeat(np.arange(4), 100),
                                     np.random.default_rng(5))["a.neck_ratio"]
        data = table[table["grid"] == "data"]
        return data, draws

    white, white_draws = measured("none")
    ar1, ar1_draws = measured("ar1")
    np.testing.assert_array_equal(ar1["q05_measured"], white["q05_measured"])  # the marginal band
    np.testing.assert_array_equal(ar1["q95_measured"], white["q95_measured"])

    def lag1(draws):
        z = (draws - x) / 0.01
        return float(np.mean(z[:, 1:] * z[:, :-1]))

    phi = np.exp(-(t[1] - t[0]) / 0.5)
    assert lag1(ar1_draws) == pytest.approx(phi, abs=0.02) and abs(lag1(white_draws)) < 0.02
    truths = 0.01 * correlate(np.random.default_rng(100).standard_normal((200, 80)), t, "ar1", 0.5)
    half = 0.5 * (ar1["q95_measured"] - ar1["q05_measured"]).to_numpy()
    q_ar1 = [miss_calibration(x + r, x, ar1_draws, half)[0] for r in truths]
    q_white = [miss_calibration(x + r, x, white_draws, half)[0] for r in truths]
    assert stats.kstest(q_ar1, "uniform").pvalue > 0.01
    assert stats.kstest(q_white, "uniform").pvalue < 1e-6


def _predictive(dataset, observable, q50, experiment, q05=None, q95=None, holdout=None):
    q50, experiment = np.asarray(q50, float), np.asarray(experiment, float)
    frame = pd.DataFrame({"dataset": dataset, "observable": observable, "grid": "data",
                          "time_s": np.arange(len(q50)), "experiment": experiment, "q50": q50,
                          "q05": q50 - 0.01 if q05 is None else q05, "q95": q50 + 0.01 if q95 is None else q95})
    if holdout:
        frame["holdout"] = holdout
    return frame


def test_model_comparison_pools_each_cases_points_and_its_holdouts():
    def case(law, n_parameters, n_experiments, *files):  # what the table reads of a Case
        return SimpleNamespace(contact=SimpleNamespace(law=law), parameters=(1,) * n_parameters,
                               experiments=(1,) * n_experiments, source_files=files, population=None)

    cases = {"joint": case("kinetic", 5, 5, "joint.yaml"),
             "joint_without_a": case("kinetic", 5, 4, "joint_without_a.yaml", "cases/joint.yaml"),
             "paper": case("paper", 30, 5, "paper.yaml")}
    evidence = {n: pd.DataFrame([{"log_evidence": z, "mc_error": 0.1, "at_posterior": True}])
                for n, z in (("joint", 10.0), ("joint_without_a", 8.0), ("paper", 12.5))}
    # neck errors 0.03 and -0.04 on two points: RMSE sqrt((0.0009 + 0.0016) / 2) = 0.035355
    fit = pd.concat([_predictive("a", "neck_ratio", [0.33, 0.36], [0.30, 0.40]),
                     _predictive("a", "temperature", [60.0, 62.0], [61.0, 63.0])])
    predictive = {n: fit for n in cases}
    # the held-out points: errors 0.02 (inside the band) and 0.05 (outside) -> RMSE 0.038079
    held = _predictive("a", "neck_ratio", [0.52, 0.65], [0.50, 0.60], q05=np.array([0.49, 0.62]),
                       q95=np.array([0.55, 0.70]), holdout="a")
    held["q05_measured"], held["q95_measured"] = [0.45, 0.55], [0.60, 0.75]  # both points inside
    held["series"], held["rmse_quantile"] = "a.neck_ratio", 0.7
    table = model_comparison_table(cases, evidence, predictive, {"joint_without_a": held})
    rows = table.set_index("case")
    assert rows.loc["joint", "neck_rmse"] == pytest.approx(0.0353553, rel=1e-5)
    assert rows.loc["paper", "temperature_rmse_K"] == pytest.approx(1.0)
    for name in ("joint", "joint_without_a"):  # its own prediction, and its base's pooled ones
        assert rows.loc[name, "holdout_rmse"] == pytest.approx(0.0380789, rel=1e-5)
        assert rows.loc[name, "holdout_inside_90_model"] == pytest.approx(0.5)
        assert rows.loc[name, "holdout_inside_90"] == pytest.approx(1.0)
        assert rows.loc[name, "holdout_experiments"] == "a"
        assert rows.loc[name, "holdout_rmse_quantile"] == 0.7  # one held-out series: its own
        assert np.isnan(rows.loc[name, "holdout_quantile_ks_p"])  # no test on one value
        assert not rows.loc[name, "holdout_extrapolated"]  # a table without the column: inside
    assert np.isnan(rows.loc["paper", "holdout_rmse"]) and rows.loc["paper", "n_parameters"] == 30
    assert rows.loc["paper", "model"] == "paper" and rows.loc["joint", "log_evidence"] == 10.0


def test_the_uniformity_of_pooled_holdout_quantiles_is_tested_over_three_or_more():
    """A base case's row pools its hold-outs: their miss quantiles are tested against the uniform
    law of honest bands (Kolmogorov-Smirnov; 0.1, 0.5, 0.9 are as uniform as three values get, D =
    7/30, exact p 0.98578), a pile near 1 fails, and fewer than three series are not tested."""
    from sintercal.comparison import quantile_uniformity

    def held(quantiles):
        parts = []
        for k, q in enumerate(quantiles):
            part = _predictive(f"e{k}", "neck_ratio", [0.5, 0.6], [0.5, 0.6], holdout=f"e{k}")
            part["series"], part["rmse_quantile"] = f"e{k}.neck_ratio", q
            parts.append(part)
        return pd.concat(parts, ignore_index=True)

    assert quantile_uniformity(held([0.1, 0.5, 0.9]), "neck_ratio") == pytest.approx(0.985778, rel=1e-5)
    assert quantile_uniformity(held([0.97, 0.99, 0.995]), "neck_ratio") < 1e-3
    assert np.isnan(quantile_uniformity(held([0.2, 0.7]), "neck_ratio"))
    assert np.isnan(quantile_uniformity(held([0.1, 0.5, 0.9]), "temperature"))


def test_the_holdout_title_says_where_each_miss_falls_and_marks_a_band_too_narrow():
    """Neck and temperature each get their RMSE and miss quantile in the hold-out figure's title;
    a quantile beyond 1 - MISS_QUANTILE_WARN is marked as a band too narrow for its miss."""
    from sintercal.report.figures import holdout_title

    neck = _predictive("e19", "neck_ratio", [0.30, 0.40], [0.33, 0.36], holdout="e19")
    neck["series"], neck["rmse_quantile"] = "e19.neck_ratio", 0.42
    temp = _predictive("e19", "temperature", [60.0, 62.0], [61.0, 65.0], holdout="e19")
    temp["series"], temp["rmse_quantile"] = "e19.temperature", 0.999
    title = holdout_title("c_without_e19", pd.concat([neck, temp], ignore_index=True)).split("\n")
    assert title[0] == "c_without_e19: e19 predicted from the other experiments' posterior"
    assert title[1] == "neck RMSE 0.0354, above 42 % of the misses its band allows"
    assert title[2] == "temperature RMSE 2.24 K, above 100 % of the misses its band allows (band too narrow)"
    assert holdout_title("c", neck.drop(columns="rmse_quantile")).count("\n") == 0


def test_absorbed_energy_is_gain_times_constant_fractions(repo_root):
    """With absorbed fractions 0.3 + 0.3 at every overlap, the absorbed laser energy over E_in is
    0.6 x laser_gain exactly; the table's statistics are those of the draws, best the best sample."""
    case = load_case(repo_root / "config/cases/ps_joint_kinetic.yaml")
    gains = np.array([10.0, 20.0, 30.0, 40.0])
    theta = np.tile([1e13, 1.0, 700.0, 2e-5, 3e7], (4, 1))
    theta[:, 1] = gains
    model = BatchModel(case, CONSTANT_ABSORPTION)
    weights = np.array([0.25, 0.25, 0.5, 0.0])  # the last sample has no posterior weight
    runs, row_weights = posterior_runs(model, theta, weights, np.array([0.0, -1.0, -2.0, 5.0]), 400, seed=1)
    table = energy_table(case, runs, row_weights)
    assert table["dataset"].tolist() == [f"ps_e{e}" for e in ENERGIES]
    np.testing.assert_allclose(table["energy_uJ"], ENERGIES, rtol=1e-12)
    np.testing.assert_allclose(table["best"], 0.6 * 40.0, rtol=1e-9)  # largest log-likelihood
    # systematic resampling of 400 draws from weights 1/4, 1/4, 1/2: counts 100, 100, 200 exactly
    np.testing.assert_allclose(table["mean"], 0.6 * (10 * 0.25 + 20 * 0.25 + 30 * 0.5), rtol=1e-9)
    np.testing.assert_allclose(table["q95"], 0.6 * 30.0, rtol=1e-9)
    assert (table["n_draws"] == 3).all()


def test_a_noise_group_with_differing_priors_names_file_and_key(project):
    doc = yaml.safe_load((project / "ps_joint_kinetic.yaml").read_text())
    doc["experiments"][2]["noise"]["neck_ratio"]["scale"] = 0.02
    text = _refusal(project, "mixed", doc)
    assert "experiments.2.noise.neck_ratio.group" in text and "ps_neck" in text
    assert "experiments.0.noise.neck_ratio" in text  # the first member it differs from


def test_a_noise_group_with_differing_correlation_grids_names_file_and_key(project):
    """Members of one group average their likelihood over one grid of correlation times: a member
    with a grid of its own is refused at the case, naming its key (not later, in the likelihood)."""
    doc = yaml.safe_load((project / "ps_joint_kinetic.yaml").read_text())
    doc["experiments"][2]["noise"]["temperature"]["correlation_time_s"] = [0.0, 0.1]
    text = _refusal(project, "mixed_grid", doc)
    assert "experiments.2.noise.temperature.correlation_time_s" in text and "ps_temperature" in text
    assert "(0.0, 0.1) against ()" in text and "experiments.0.noise.temperature" in text


def test_an_unbroken_ar1_series_across_a_jump_names_file_and_key(project):
    """The PS temperature files jump at the pulse end between t = 0.8 and 0.800001 s; without the
    break there the AR(1) likelihood is dominated by that one step, and the case is refused."""
    from sintercal.problem import observations_from_case

    doc = yaml.safe_load((project / "ps_e23.yaml").read_text())
    assert doc["experiments"][0]["noise"]["temperature"]["correlation_breaks_s"] == [0.8]
    del doc["experiments"][0]["noise"]["temperature"]["correlation_breaks_s"]
    text = _refusal(project, "unbroken", doc)
    assert "experiments.0.noise.temperature.correlation_breaks_s" in text
    assert "0.8 -> 0.800001" in text
    doc["experiments"][0]["noise"]["temperature"]["correlation"] = "matern32"  # a smooth one too
    text = _refusal(project, "unbroken_smooth", doc)
    assert "experiments.0.noise.temperature.correlation_breaks_s" in text and "(matern32)" in text
    for name in ("ps_joint_kinetic_smooth_temperature", "ps_joint_kinetic_pooled_smooth_temperature"):
        observations_from_case(load_case(project / f"{name}.yaml"))
    for name in ("ps_e19", "ps_e23_kinetic", "ps_joint", "ps_joint_kinetic"):  # the shipped ones pass
        observations_from_case(load_case(project / f"{name}.yaml"))


def test_the_ps_temperature_files_are_one_curve_counted_once(repo_root):
    """The five PS temperature files are one curve scaled by the laser energy (to the files'
    rounding), so the joint cases count it once: the likelihood does not change when the other
    four are replaced, and a hold-out of the first energy counts the next one's."""
    from sintercal.calibration.likelihood import compute_log_likelihood, grouped_sums
    from sintercal.problem import observations_from_case

    rise = {}
    for e in ENERGIES:
        t = pd.read_csv(repo_root / f"data/experimental/ps_e{e}_temperature.csv", comment="#")
        rise[e] = (t["time_s"].to_numpy(), t["temperature_C"].to_numpy() - 53.0)
    for e in ENERGIES[1:]:
        np.testing.assert_array_equal(rise[e][0], rise[19][0])
        np.testing.assert_allclose(rise[e][1], rise[19][1] * e / 19, rtol=0, atol=2e-5)
    assert rise[19][1].max() > 15.0  # a real rise, not a flat line

    rng = np.random.default_rng(11)
    for name in ("ps_joint", "ps_joint_kinetic"):
        case = load_case(repo_root / f"config/cases/{name}.yaml")
        obs = observations_from_case(case)
        sims = {exp.name: (exp.times, exp.values[0][None, None, :] + rng.normal(0, 0.02 if "neck" in exp.name
                                                                              else 2.0, (3, 1, exp.n_times)))
                for exp in obs}
        before = compute_log_likelihood(obs, sims, 3)
        for e in ENERGIES[1:]:
            t, x = sims[f"ps_e{e}.temperature_K"]
            sims[f"ps_e{e}.temperature_K"] = (t, x + 50.0)  # 50 K off: would dominate if counted
        np.testing.assert_array_equal(compute_log_likelihood(obs, sims, 3), before)
        sims["ps_e19.temperature_K"] = (sims["ps_e19.temperature_K"][0], sims["ps_e19.temperature_K"][1] + 10.0)
        assert np.all(compute_log_likelihood(obs, sims, 3) < before - 5.0)  # the counted curve
    held = load_case(repo_root / "config/cases/ps_joint_kinetic_without_e19.yaml")
    obs = observations_from_case(held)
    # each series off its data by its own constant (e K): the group's sums are then ps_e21's alone
    series = [(exp, exp.values[0][None, None, :] + float(exp.name[4:6])) for exp in obs]
    noise, s, n, log_det = grouped_sums(series)[("group", "ps_temperature")]
    e21 = next(exp for exp in obs if exp.name == "ps_e21.temperature_K")
    s21, d21 = e21.noise.sum_of_squares(np.full((1, e21.n_times), 21.0), e21.times)
    assert n == e21.n_times == 141
    np.testing.assert_allclose(s, s21, rtol=1e-12)
    np.testing.assert_allclose(log_det, d21, rtol=1e-12)
    assert grouped_sums(series)[("group", "ps_neck")][2] == sum(e.n_times for e in obs
                                                                 if e.name.endswith("neck_ratio"))


def test_one_curve_must_agree_across_its_group(project):
    doc = yaml.safe_load((project / "ps_joint_kinetic.yaml").read_text())
    del doc["experiments"][3]["noise"]["temperature"]["one_curve"]
    assert "experiments.3.noise.temperature.one_curve" in _refusal(project, "mixed_curve", doc)


def test_one_curve_members_must_share_their_times(project):
    """Copies of one curve share its times; a member on other times is refused, file and key named."""
    data = project.parent.parent / "data/experimental"
    lines = (data / "ps_e21_temperature.csv").read_text().splitlines()
    (data / "ps_e21_temperature_short.csv").write_text("\n".join(lines[:-10]) + "\n")
    doc = yaml.safe_load((project / "ps_joint_kinetic.yaml").read_text())
    doc["experiments"][1]["temperature"] = "../../data/experimental/ps_e21_temperature_short.csv"
    text = _refusal(project, "short_curve", doc)
    assert "experiments.1.noise.temperature.one_curve" in text
    assert "131 times differ from the 141" in text
