"""Parity of the `mercurydpm` contact law with real MercuryDPM outputs (isothermal neck growth)."""

import numpy as np
import pandas as pd
import pytest

from sintercal.config import load_case
from sintercal.engine import build_scene, simulate
from sintercal.engine.layout import REGIME_ADHESIVE, REGIME_VISCOELASTIC, REGIME_VISCOUS


@pytest.fixture(scope="module")
def reference(data_dir):
    ref = data_dir / "mercurydpm_neckgrowth"
    samples = pd.concat([pd.read_csv(ref / "samples.csv"), pd.read_csv(ref / "extra_samples.csv")])
    curves = pd.concat([pd.read_csv(ref / "neck_ratio.csv"), pd.read_csv(ref / "extra_neck_ratio.csv")])
    return samples.reset_index(drop=True), curves


@pytest.fixture(scope="module")
def parity_run(repo_root, reference):
    samples, _ = reference
    case = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    scene = build_scene(case)
    values = {"fluidity": samples["fluidity_C1_per_Pa_s"].to_numpy(),
              "separation_distance": samples["separation_distance_delta_c_m"].to_numpy()}
    return scene, simulate(scene, values)


def test_output_instants_are_the_reference_steps(parity_run, reference):
    scene, res = parity_run
    _, curves = reference
    steps = curves[curves["sample"] == 0].sort_values("row")["step"].to_numpy()
    assert scene.dt == 1.8094585370294287e-06
    assert scene.n_steps == 11053031
    np.testing.assert_array_equal(scene.out_steps, steps)
    assert len(res.times_s) == 122


@pytest.mark.parametrize("published", [True, False], ids=["published", "extra"])
def test_every_reference_run_reproduced(parity_run, reference, published):
    _, res = parity_run
    samples, curves = reference
    worst = 0.0
    for i, sample in enumerate(samples["sample"]):
        if (sample < 100) != published:
            continue
        ref = curves[curves["sample"] == sample].sort_values("row")["neck_ratio"].to_numpy()
        err = np.max(np.abs(res.neck_ratio[i] - ref))
        worst = max(worst, err)
        assert err <= 1e-6, f"sample {sample}: max |d a/R| = {err:.3e} (a logic difference)"
    # published files carry 10 significant digits; the extra runs full precision
    assert worst <= (1e-9 if published else 1e-12)


def test_regimes_of_the_extra_runs(parity_run, reference):
    samples, _ = reference
    _, res = parity_run
    idx = {s: i for i, s in enumerate(samples["sample"])}
    # all start below the JKR radius (a/R(0) = 0.00447 < 0.0139862)
    assert np.all(res.regime[:, 0] == REGIME_ADHESIVE)
    # 101 (delta_c = 1e-4 m: switch a_v/R > 1) stays visco-elastic; 102 is viscous from row 1 on
    assert np.all(res.regime[idx[101], 1:] == REGIME_VISCOELASTIC)
    assert np.all(res.regime[idx[102], 1:] == REGIME_VISCOUS)
    # 100 passes the switch (a_v/R = 0.02717 for delta_c = 1e-9 m) but C1 = 1e-3 barely grows it
    assert np.all(res.regime[idx[100], 1:] == REGIME_VISCOUS)
    assert np.ptp(res.neck_ratio[idx[100], 1:]) < 1e-4
