"""``sintercal simulate``: output format and row-by-row agreement with a MercuryDPM run."""

import numpy as np
import pandas as pd

from sintercal.cli import main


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
