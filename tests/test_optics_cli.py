"""``sintercal raytrace`` and ``sintercal absorption-fit``."""

import csv

import h5py
import numpy as np
import pytest

from sintercal.cli import main


@pytest.fixture(autouse=True)
def _in_project(repo_root, monkeypatch):
    """``--material pa12`` names config/materials/pa12.yaml of the working directory."""
    monkeypatch.chdir(repo_root)


def test_raytrace_writes_the_columns(tmp_path, capsys):
    out = tmp_path / "rt.csv"
    rc = main(["raytrace", "--material", "pa12", "--overlap", "-0.2,0,1", "--rays", "2000", "--seed", "3",
               "--method", "marching", "--angle", "30", "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out)))
    assert list(rows[0]) == ["overlap_ratio", "e_abs_particle1", "e_abs_particle2", "e_abs_total", "escaped",
                             "std_error", "seconds"]
    assert [float(r["overlap_ratio"]) for r in rows] == [-0.2, 0.0, 1.0]
    assert float(rows[0]["e_abs_total"]) == 0.0 and float(rows[0]["escaped"]) == pytest.approx(1.0)
    assert float(rows[2]["e_abs_particle1"]) == float(rows[2]["e_abs_particle2"])
    assert float(rows[2]["e_abs_total"]) == pytest.approx(0.9568, abs=1e-3)
    assert all(0 < float(r["seconds"]) < 10 for r in rows)
    # same seed, same numbers
    main(["raytrace", "--material", "pa12", "--overlap", "-0.2,0,1", "--rays", "2000", "--seed", "3",
          "--method", "marching", "--out", str(tmp_path / "again.csv")])
    again = list(csv.DictReader(open(tmp_path / "again.csv")))
    assert [r["e_abs_total"] for r in again] == [r["e_abs_total"] for r in rows]


@pytest.mark.parametrize("argv,needle", [
    (["--material", "pa6", "--overlap", "0", "--rays", "10"], "unknown material 'pa6'"),
    (["--material", "ps", "--overlap", "1.2", "--rays", "10"], "overlap_ratio = 1.2"),
    (["--material", "ps", "--overlap", "-1.5", "--rays", "10"], "overlap_ratio = -1.5"),
    (["--material", "ps", "--overlap", "0", "--rays", "0"], "n_rays = 0"),
    (["--material", "ps", "--overlap", "a,b", "--rays", "10"], "--overlap = 'a,b'"),
    # the exact method never steps, but a fraction outside its range is a mistake all the same
    (["--material", "ps", "--overlap", "0", "--rays", "10", "--step-fraction", "5"],
     "--step-fraction must lie in (0, 1], got 5.0"),
])
def test_raytrace_bad_input_is_one_line(argv, needle, tmp_path, capsys):
    rc = main(["raytrace", *argv, "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err and "\n" not in err


def test_absorption_fit_outputs(tmp_path):
    h5p, csvp, png, t6 = (tmp_path / n for n in ("ps.h5", "ps.csv", "ps.png", "t6.csv"))
    rc = main(["absorption-fit", "--material", "ps", "--rays", "4000", "--seed", "1", "--out-h5", str(h5p),
               "--out-csv", str(csvp), "--plot", str(png), "--table6-csv", str(t6)])
    assert rc == 0
    with h5py.File(h5p) as h5:
        r = h5["table/overlap_ratio"][()]
        assert r[0] == pytest.approx(-1 / 3) and r[-1] == 1.0
        assert h5["fit"].attrs["meta_material"] == "ps"
    rows = list(csv.DictReader(open(csvp)))
    assert np.max(np.abs([float(x["residual_particle1"]) for x in rows])) < 0.01
    assert png.stat().st_size > 10_000
    assert len(list(csv.DictReader(open(t6)))) == 5


@pytest.mark.parametrize("argv,needle", [
    ([], "nothing to write"),
    (["--plot", "fit.png", "--table-points", "0"], "--table-points must be an integer >= 2, got 0"),
])
def test_absorption_fit_refuses_before_the_sweep(argv, needle, tmp_path, capsys, monkeypatch):
    """A fit that would write nothing, or whose table cannot be built, is refused before the
    sweep's seconds to minutes, not after them."""
    def refuse(*args, **kwargs):
        raise AssertionError("swept before the arguments were checked")

    monkeypatch.setattr("sintercal.optics.fit.absorption_fit_for_material", refuse)
    monkeypatch.chdir(tmp_path)
    rc = main(["absorption-fit", "--material", "ps", "--rays", "100", *argv])
    assert rc == 2 and needle in capsys.readouterr().err
