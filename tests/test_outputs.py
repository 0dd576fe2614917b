"""A case's outputs built once: sintercal.outputs.case_results computes every table and writes
nothing; the writers then write exactly those tables."""

import numpy as np
import pandas as pd

from sintercal.outputs import TABLES, case_results, write_case_tables
from sintercal.pipeline import calibrate_case
from sintercal.problem import BatchModel

FILTER = {"n_samples": 8, "posterior_ess": 8}


def _files(root):
    return {p: p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def test_case_results_writes_nothing_and_the_writers_write_its_tables(repo_root, tmp_path):
    import h5py

    from sintercal.io.absorption import write_raytrace
    from sintercal.io.tables import read_csv

    # an isothermal case (no laser): its engine takes no absorption table, so calibration.h5
    # records zeros on the traced grid [r_min, 1] of the material's raytrace.h5
    sweep = pd.DataFrame({c: np.linspace(-0.5, 1.0, 4) if c == "overlap_ratio" else np.full(4, 0.25)
                          for c in ("overlap_ratio", "e_abs_particle1", "e_abs_particle2", "std_error",
                                    "escaped", "cut_off", "change_on_doubling", "seconds")})
    raytrace = tmp_path / "raytrace.h5"
    write_raytrace(raytrace, None, sweep)
    case_path = repo_root / "config/cases/pa12_isothermal.yaml"
    case, space, obs, settings, store = calibrate_case(case_path, None, FILTER, 2, 5, tmp_path / "store")
    before = _files(tmp_path)
    results = case_results(store, (case, space, obs, settings), model=BatchModel(case), root_seed=5,
                           raytrace_path=raytrace, absorption_path=None, table_points=7)
    assert _files(tmp_path) == before  # nothing written, nothing touched
    assert set(results.tables) == set(TABLES) and results.last is results.records[-1]
    (r, e1, e2), source = results.absorption
    np.testing.assert_array_equal(r, np.linspace(-0.5, 1.0, 7))
    assert source == "no laser" and not e1.any() and not e2.any()
    assert results.tables["energy"].empty  # no laser: no absorbed energy

    out = {name: tmp_path / "out" / f"{name}.csv" for name in TABLES}
    out.update(h5=tmp_path / "out/calibration.h5", netcdf=tmp_path / "out/posterior.nc")
    write_case_tables(results, out, workflow_config={"filter": FILTER}, seed=0, root_seed=5,
                      raytrace_path=raytrace)
    for name in TABLES:
        back = read_csv(out[name])
        assert list(back.columns) == list(results.tables[name].columns), name
        assert len(back) == len(results.tables[name]), name
    post = read_csv(out["posterior"])
    np.testing.assert_allclose(post["q50"], results.tables["posterior"]["q50"], rtol=1e-11)
    with h5py.File(out["h5"], "r") as f:
        assert f["absorption_fit"].attrs["source"] == "no laser"
        np.testing.assert_array_equal(f["absorption_fit/table/overlap_ratio"][()], r)
        assert f["absorption_fit/table/e_abs_particle1"].attrs["units"] == "1"


def test_no_table_module_imports_matplotlib():
    """The modules the table jobs run (and their imports) leave matplotlib unimported: only the
    plot rules' sintercal.report draws."""
    import subprocess
    import sys

    modules = ["sintercal.pipeline", "sintercal.outputs", "sintercal.predictive", "sintercal.comparison",
               "sintercal.io.tables", "sintercal.io.results", "sintercal.io.netcdf", "sintercal.io.absorption",
               "sintercal.io.batch", "sintercal.calibration", "sintercal.problem", "sintercal.config"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + "print('matplotlib' in sys.modules, 'sintercal.report' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr


def test_a_shorter_run_on_a_longer_runs_store_reports_its_own_iterations(repo_root, tmp_path):
    """The iteration cap is no part of the store key (a longer run extends a shorter one), so a
    store can hold more analysed iterations than the run that reads it made: the filter returns
    and the tables report the first max_iterations of them, the tables of a fresh run of that
    length, not the longer run's."""
    filter_cfg = {"n_samples": 8, "posterior_ess": 1e6}  # never converges: every run uses its cap
    case_path = repo_root / "config/cases/pa12_isothermal.yaml"

    def tables(store_dir, n, cap=None):
        problem = calibrate_case(case_path, None, filter_cfg, n, 5, store_dir)
        results = case_results(problem[4], problem[:4], model=BatchModel(problem[0]), root_seed=5,
                               raytrace_path=None, absorption_path=None, table_points=7,
                               max_iterations=cap)
        return problem[4], results

    store, _ = tables(tmp_path / "long", 4)
    assert sum(r.analysed for r in store.read()) == 4
    _, shorter = tables(tmp_path / "long", 2, cap=2)
    _, fresh = tables(tmp_path / "fresh", 2, cap=2)
    assert [r.iteration for r in shorter.records] == [0, 1]
    for name in ("posterior", "samples", "evidence"):
        pd.testing.assert_frame_equal(shorter.tables[name], fresh.tables[name])
    _, uncapped = tables(tmp_path / "long", 2)
    assert len(uncapped.records) == 4  # without the cap: every analysed iteration of the store


def test_calibration_h5_copies_the_store_groups_as_writing_the_records_would(repo_root, tmp_path):
    """calibration.h5 takes each iteration's group from its store file (h5py's copy): every
    member, attribute and dataset, the checksum included, equals what writing the records read
    from the store again gives."""
    import dataclasses

    import h5py

    from sintercal.calibration.store import checksum

    case_path = repo_root / "config/cases/pa12_isothermal.yaml"
    case, space, obs, settings, store = calibrate_case(case_path, None, FILTER, 3, 5, tmp_path / "store")
    results = case_results(store, (case, space, obs, settings), model=BatchModel(case), root_seed=5,
                           raytrace_path=None, absorption_path=None, table_points=7)
    assert sorted(results.record_files) == [r.iteration for r in results.records] == [0, 1, 2]
    written = dataclasses.replace(results, record_files={})
    paths = {}
    for label, r in (("copied", results), ("written", written)):
        out = {name: tmp_path / label / f"{name}.csv" for name in TABLES}
        out.update(h5=tmp_path / label / "calibration.h5", netcdf=tmp_path / label / "posterior.nc")
        write_case_tables(r, out, workflow_config={"filter": FILTER}, seed=0, root_seed=5,
                          raytrace_path=None)
        paths[label] = out["h5"]

    def content(group):
        items = {}

        def collect(name, obj):  # returns None: visititems stops at the first non-None return
            items[name] = obj

        group.visititems(collect)
        assert len(items) > 1  # every member, not only the first
        out = {"": dict(group.attrs)}
        for name, obj in items.items():
            out[name] = dict(obj.attrs)
            if isinstance(obj, h5py.Dataset):
                out[name]["()"] = obj[()]
        return out

    with h5py.File(paths["copied"], "r") as a, h5py.File(paths["written"], "r") as b:
        assert sorted(a["iterations"]) == sorted(b["iterations"]) == ["000", "001", "002"]
        for k in a["iterations"]:
            ga, gb = a["iterations"][k], b["iterations"][k]
            # no series renamed (a neck has no unit suffix): the checksum holds for the copy
            assert checksum(ga) == checksum(gb) == ga.attrs["checksum"] == gb.attrs["checksum"]
            ca, cb = content(ga), content(gb)
            assert ca.keys() == cb.keys()
            for name in ca:
                assert ca[name].keys() == cb[name].keys(), name
                for key in ca[name]:
                    np.testing.assert_array_equal(ca[name][key], cb[name][key], err_msg=f"{k}/{name}@{key}")
        assert sorted(a) == sorted(b)
