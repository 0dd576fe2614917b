"""``sintercal simulate``: output format and row-by-row agreement with a MercuryDPM run."""

import numpy as np
import pandas as pd

from sintercal.cli import main
from sintercal.config import load_case


def test_simulate_isothermal_matches_reference_row_by_row(repo_root, data_dir, tmp_path):
    out = tmp_path / "run.csv"
    rc = main(["simulate", str(repo_root / "config/cases/pa12_isothermal.yaml"),
               "--param", "fluidity=2.0", "--param", "separation_distance=1e-3", "--out", str(out)])
    assert rc == 0
    frame = pd.read_csv(out)
    assert list(frame.columns) == ["time_s", "neck_ratio", "temperature_p1_C", "temperature_p2_C"]
    ref = pd.read_csv(data_dir / "mercurydpm_neckgrowth/extra_neck_ratio.csv")
    ref = ref[ref["sample"] == 103].sort_values("row")
    assert len(frame) == len(ref) == 122
    np.testing.assert_allclose(frame["time_s"], ref["time_s"], rtol=1e-15)
    assert np.max(np.abs(frame["neck_ratio"].to_numpy() - ref["neck_ratio"].to_numpy())) <= 1e-9


def test_simulate_batch_and_errors(repo_root, tmp_path, capsys):
    params = tmp_path / "p.csv"
    pd.DataFrame({"fluidity": [0.1, 1.0], "separation_distance": [1e-7, 1e-9]}).to_csv(params, index=False)
    case = str(repo_root / "config/cases/pa12_isothermal.yaml")
    out = tmp_path / "batch.csv"
    assert main(["simulate", case, "--params-csv", str(params), "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert list(frame.columns)[0] == "sample" and sorted(frame["sample"].unique()) == [0, 1]
    assert main(["simulate", case, "--param", "C1=1", "--out", str(out)]) == 2
    assert "unknown parameter(s) ['C1']" in capsys.readouterr().err
    assert main(["simulate", case, "--param", "fluidity=abc", "--out", str(out)]) == 2
    assert "not a number" in capsys.readouterr().err


# ---------------------------------------------------------------------------- bad input, refused early

import pytest  # noqa: E402

FLAT = (0.0, 1.0, np.full(2, 0.45), np.full(2, 0.45))


@pytest.fixture()
def iso(repo_root):
    return str(repo_root / "config/cases/pa12_isothermal.yaml")


@pytest.fixture()
def no_compute(monkeypatch):
    """Fail the test if the command traces, builds a scene or simulates."""
    def refuse(*args, **kwargs):
        raise AssertionError("computed before the input was checked")

    monkeypatch.setattr("sintercal.io.absorption.absorption_table", refuse)
    monkeypatch.setattr("sintercal.engine.build_scene", refuse)
    monkeypatch.setattr("sintercal.engine.simulate", refuse)


def _csv(path, **columns):
    pd.DataFrame(columns).to_csv(path, index=False)
    return str(path)


def test_missing_params_csv_columns_are_named(iso, tmp_path, capsys, no_compute):
    params = _csv(tmp_path / "p.csv", fluidity=[0.1, 1.0])
    assert main(["simulate", iso, "--params-csv", params, "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "missing column(s) ['separation_distance']" in err and params in err


def test_header_only_params_csv_is_refused(iso, tmp_path, capsys, no_compute):
    params = tmp_path / "p.csv"
    params.write_text("fluidity,separation_distance\n")
    assert main(["simulate", iso, "--params-csv", str(params), "--out", str(tmp_path / "o.csv")]) == 2
    assert "no rows" in capsys.readouterr().err


def test_out_in_missing_directory_is_refused_before_computing(iso, tmp_path, capsys, no_compute):
    out = tmp_path / "nodir" / "o.csv"
    assert main(["simulate", iso, "--param", "fluidity=1", "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err and not out.exists()


def test_unknown_name_is_refused_before_tracing(repo_root, tmp_path, capsys, no_compute):
    case = str(repo_root / "config/cases/ps_e23.yaml")  # a laser case: its table would be traced
    assert main(["simulate", case, "--param", "C1=1", "--out", str(tmp_path / "o.csv")]) == 2
    assert "unknown parameter(s) ['C1']" in capsys.readouterr().err


def test_bad_value_is_refused_before_tracing(repo_root, tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("traced or simulated before the values were checked")

    monkeypatch.setattr("sintercal.io.absorption.absorption_table", refuse)
    monkeypatch.setattr("sintercal.engine.simulate", refuse)
    case = str(repo_root / "config/cases/ps_e23.yaml")
    assert main(["simulate", case, "--param", "stiffness=-1e-4", "--out", str(tmp_path / "o.csv")]) == 2
    assert "'stiffness' must be >= 0" in capsys.readouterr().err


def test_param_with_params_csv_sets_every_row(iso, tmp_path, capsys):
    """--param fills a parameter for every row of --params-csv (documented); giving it twice is refused."""
    merged, full = tmp_path / "merged.csv", tmp_path / "full.csv"
    rows = _csv(tmp_path / "p.csv", fluidity=[0.1, 1.0])
    assert main(["simulate", iso, "--params-csv", rows, "--param", "separation_distance=1e-7",
                 "--out", str(merged)]) == 0
    both = _csv(tmp_path / "q.csv", fluidity=[0.1, 1.0], separation_distance=[1e-7, 1e-7])
    assert main(["simulate", iso, "--params-csv", both, "--out", str(full)]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(merged), pd.read_csv(full))
    assert main(["simulate", iso, "--params-csv", both, "--param", "fluidity=1", "--out", str(merged)]) == 2
    assert "given both as column(s) and as --param" in capsys.readouterr().err


def test_pipeline_samples_csv_is_accepted(iso, tmp_path):
    """The pipeline's samples.csv (unit-suffixed parameter columns, bookkeeping columns) runs as a batch."""
    from sintercal.calibration.summary import column_name

    fluidity, delta_c = [0.1, 1.0, 10.0], [1e-7, 1e-9, 1e-5]
    samples = pd.DataFrame({"iteration": [5, 5, 5], "sample": [0, 1, 2],
                            column_name("fluidity", "1/(Pa s)"): fluidity,
                            column_name("separation_distance", "m"): delta_c,
                            "chi2": [1.0, 2.0, 3.0], "weight": [0.5, 0.3, 0.2], "failed": [False] * 3})
    assert column_name("fluidity", "1/(Pa s)") != "fluidity"
    samples.to_csv(tmp_path / "samples.csv", index=False)
    plain = _csv(tmp_path / "plain.csv", fluidity=fluidity, separation_distance=delta_c)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["simulate", iso, "--params-csv", str(tmp_path / "samples.csv"), "--out", str(a)]) == 0
    assert main(["simulate", iso, "--params-csv", plain, "--out", str(b)]) == 0
    out = pd.read_csv(a)
    pd.testing.assert_frame_equal(out, pd.read_csv(b))
    assert sorted(out["sample"].unique()) == [0, 1, 2]
    # row 2 is the run of its own values (the columns were read, not defaulted)
    single = tmp_path / "single.csv"
    assert main(["simulate", iso, "--param", "fluidity=10", "--param", "separation_distance=1e-5",
                 "--out", str(single)]) == 0
    row2 = out[out["sample"] == 2].drop(columns="sample").reset_index(drop=True)
    pd.testing.assert_frame_equal(row2, pd.read_csv(single), rtol=0, atol=0)
    assert np.ptp(out.groupby("sample")["neck_ratio"].last()) > 0.01


def test_all_samples_failed_exits_nonzero(repo_root, tmp_path, capsys, monkeypatch):
    """A 1e4-fold laser energy heats the PS pair without bound: every sample fails, nothing is written."""
    monkeypatch.setattr("sintercal.io.absorption.absorption_table", lambda case, *a, **k: FLAT)
    out = tmp_path / "o.csv"
    case = str(repo_root / "config/cases/ps_e23.yaml")
    assert main(["simulate", case, "--param", "laser_gain=1e4", "--allow-outside-box", "--out", str(out)]) == 2
    assert "every sample failed" in capsys.readouterr().err and not out.exists()


def test_draws_from_a_posterior_file_span_it(repo_root, tmp_path):
    """posterior.nc's equal-weight draws are a systematic resample in the samples' order, so
    neighbours repeat a sample: ``--draws N`` takes N evenly spaced through the file (its first
    and last included), not its first N, and all of them where it holds no more."""
    import xarray as xr

    from sintercal.commands.simulate import _read_calibrated
    from sintercal.config import load_case

    case = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    ordered = np.repeat(np.arange(100.0), 4)[None]  # 400 draws of 100 samples, 4 in a row
    post = xr.Dataset({"fluidity": (("chain", "draw"), ordered),
                       "separation_distance": (("chain", "draw"), 1e-9 * (1.0 + ordered))})
    path = tmp_path / "posterior.nc"
    post.to_netcdf(path, group="posterior", engine="h5netcdf")
    values, n = _read_calibrated(str(path), case, "q50", 10)
    assert n == 10 and values["fluidity"][0] == 0.0 and values["fluidity"][-1] == 99.0
    assert len(set(values["fluidity"])) == 10  # ten different samples, where the first 10 are 3
    values, n = _read_calibrated(str(path), case, "q50", 1000)
    assert n == 400 and np.array_equal(values["fluidity"], ordered[0])


def test_out_over_an_input_is_refused_before_computing(iso, tmp_path, capsys, no_compute):
    """--out (or the values file beside it) naming the case file, the batch or the calibrated set
    would overwrite that input: refused, the input left as it was."""
    import shutil

    case = tmp_path / "pa12_isothermal.yaml"
    shutil.copy(iso, case)
    text = case.read_text()
    assert main(["simulate", str(case), "--param", "fluidity=1", "--out", str(case)]) == 2
    assert "is the input case" in capsys.readouterr().err and case.read_text() == text
    params = _csv(tmp_path / "p.csv", fluidity=[0.1, 1.0], separation_distance=[1e-6, 2e-6])
    assert main(["simulate", iso, "--params-csv", params, "--out", params]) == 2
    assert "is the input --params-csv" in capsys.readouterr().err
    beside = str(tmp_path / "run.parameters.csv")  # the values file of --out run.csv
    _csv(beside, fluidity=[0.1], separation_distance=[1e-6])
    assert main(["simulate", iso, "--params-csv", beside, "--out", str(tmp_path / "run.csv")]) == 2
    assert "is the input --params-csv" in capsys.readouterr().err


def test_a_calibrated_set_of_another_case_is_refused(repo_root, tmp_path, capsys, no_compute):
    """pa12_e192's summary shares parameter names with ps_e19's but calibrates pulse_start too:
    run on ps_e19 it would take that case's values for the shared names and drop the rest."""
    import h5py

    ps, pa12 = (load_case(repo_root / f"config/cases/{n}.yaml") for n in ("ps_e19", "pa12_e192"))
    names = [p.name for p in pa12.parameters]
    summary = _csv(tmp_path / "posterior_summary.csv", parameter=names, q50=np.ones(len(names)))
    out = str(tmp_path / "o.csv")
    case = str(repo_root / "config/cases/ps_e19.yaml")
    assert main(["simulate", case, "--from", summary, "--out", out]) == 2
    err = capsys.readouterr().err
    assert "of another case than 'ps_e19'" in err and "calibrates ['pulse_start']" in err
    h5 = tmp_path / "calibration.h5"  # ps_e19's own parameters, but another case's file
    ps_names = [p.name for p in ps.parameters]
    with h5py.File(h5, "w") as f:
        f.attrs["case"] = "ps_e21"
        f.create_dataset("posterior/q50", data=np.ones(len(ps_names))).attrs["names"] = ps_names
    assert main(["simulate", case, "--from", str(h5), "--out", out]) == 2
    assert "a calibration of case 'ps_e21', not of 'ps_e19'" in capsys.readouterr().err


def test_a_parameter_given_twice_in_a_batch_is_refused(iso, tmp_path, capsys, no_compute):
    """Two columns of one parameter (the same name twice, or bare and with its unit suffix): one of
    them would have been run and the other ignored."""
    out = str(tmp_path / "o.csv")
    twice = tmp_path / "twice.csv"
    twice.write_text("fluidity,fluidity,separation_distance\n1,5,1e-6\n")
    assert main(["simulate", iso, "--params-csv", str(twice), "--out", out]) == 2
    assert "column(s) ['fluidity'] given more than once" in capsys.readouterr().err
    both = _csv(tmp_path / "both.csv", fluidity=[1.0], fluidity_1_per_pa_s=[7.0], separation_distance=[1e-6])
    assert main(["simulate", iso, "--params-csv", both, "--out", out]) == 2
    assert "parameter 'fluidity' given twice, as columns ['fluidity', 'fluidity_1_per_pa_s']" in capsys.readouterr().err


def test_draws_without_a_posterior_file_are_refused(repo_root, iso, tmp_path, capsys, no_compute):
    """--draws only means something with a posterior.nc: asked of a summary (one set) or of no
    file at all it would have run one sample without a word."""
    out = str(tmp_path / "o.csv")
    assert main(["simulate", iso, "--param", "fluidity=1", "--draws", "7", "--out", out]) == 2
    assert "--draws 7: draws come from --from a posterior.nc; none is given" in capsys.readouterr().err
    summary = _csv(tmp_path / "posterior_summary.csv", parameter=["fluidity", "separation_distance"],
                   q50=[1.0, 1e-6])
    assert main(["simulate", iso, "--from", summary, "--draws", "7", "--out", out]) == 2
    assert "draws come from a posterior.nc only" in capsys.readouterr().err


def test_a_missing_absorption_file_is_named_as_missing(repo_root, tmp_path, capsys):
    case = str(repo_root / "config/cases/ps_e23.yaml")
    missing = str(tmp_path / "absorption_fit.h5")
    assert main(["simulate", case, "--absorption", missing, "--out", str(tmp_path / "o.csv")]) == 2
    assert f"--absorption {missing}: file not found" in capsys.readouterr().err


def test_a_misspelt_unit_suffix_is_named(iso, tmp_path, capsys, no_compute):
    """A column with another unit suffix than the parameter's own is not taken for it: the error
    says which column was not recognised and how the parameter is spelt."""
    params = _csv(tmp_path / "p.csv", fluidity_K=[0.1], separation_distance=[1e-6])
    assert main(["simulate", iso, "--params-csv", params, "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "missing column(s) ['fluidity']" in err
    assert "'fluidity_K' is no spelling of 'fluidity' (give 'fluidity' or 'fluidity_1_per_pa_s')" in err


def test_another_materials_absorption_table_is_refused(repo_root, tmp_path, capsys, no_compute):
    """A traced table records its material (the fit's meta_material): PA12's table on a PS case
    ran PS with PA12's absorbed fractions without a word."""
    import h5py

    from sintercal.io.absorption import write_table_group

    table = tmp_path / "absorption_fit.h5"
    r = np.linspace(0.0, 1.0, 11)
    with h5py.File(table, "w") as f:
        write_table_group(f, (r, np.full_like(r, 0.3), np.full_like(r, 0.2)), "test")
        f.create_group("fit").attrs["meta_material"] = "pa12"
    case = str(repo_root / "config/cases/ps_e23.yaml")
    assert main(["simulate", case, "--absorption", str(table), "--out", str(tmp_path / "o.csv")]) == 2
    assert (f"--absorption {table}: traced for material 'pa12' (fit attribute meta_material), but case "
            f"'ps_e23' is of material 'ps'") in capsys.readouterr().err
    # a PS table is taken for the PS case, and so is a table that names no material (constants)
    from sintercal.commands.simulate import _read_table

    with h5py.File(table, "a") as f:
        f["fit"].attrs["meta_material"] = "ps"
    assert _read_table(str(table), load_case(case))[0] == 0.0
    with h5py.File(table, "a") as f:
        del f["fit"]
    assert np.all(_read_table(str(table), load_case(case))[2] == 0.3)
