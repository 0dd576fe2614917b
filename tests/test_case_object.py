"""The loaded case as a typed, frozen object (sintercal.config.Case): its fields, its immutability,
derived cases, the errors of a case built in memory, and the mapping the store key hashes."""

import dataclasses
import glob
import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sintercal.config import Case, experiment_radius_m, load_case, restrict_case
from sintercal.errors import ConfigError
from sintercal.pipeline import physics_metadata
from sintercal.predictive import holdout_case

REPO = Path(__file__).resolve().parents[1]
POOLED = REPO / "config" / "cases" / "pa12_isothermal_pooled.yaml"

# A project of this test's own (material, cases, data): its store content is pinned below.
MATERIAL = """\
name: m
radius_m: 30.0e-6
density_kg_m3: 1000.0
thermal_conductivity_W_mK: 0.2
thermal_expansion_1_K: 1.0e-4
heat_capacity_J_kgK: 1200.0
surface_tension_N_m: 0.03
youngs_modulus_Pa: 1.5e9
poisson_ratio: 0.35
melting_temperature_C: 180.0
optics: {refractive_index: 1.5, attenuation_coefficient_1_m: 30000.0}
laser: {spot_radius_m: 15.0e-6, beam_angle_from_normal_deg: 30.0}
"""

POOLED_CASE = """\
name: pooled
description: three isothermal pairs, one held out, one to predict
material: m
holdout: c
scene: {chamber_temperature_C: 180.0, end_time_s: 2.0, heat: false, initial_state: rest}
contact: {law: mercurydpm_stable, softening: false}
integration: {output: {rows: 60}}
fixed: {stiffness: 3.0e-4, kc_ratio: 2, initial_neck_ratio: 0.01}
parameters:
  - {name: fluidity, unit: 1/(Pa s), lower: 1.0e-3, upper: 100.0, scale: log}
  - {name: sep, model: separation_distance, unit: m, lower: 1.0e-9, upper: 1.0e-3, scale: log, default: 1.0e-6}
population:
  parameter: fluidity
  spread: {upper: 1}
  effect_bound: 5.0
  covariate: {name: radius_m, slope_bound: 3.0}
experiments:
  - {name: a, neck_ratio: ../../data/a.csv, scene: {radius_m: 25.0e-6},
     noise: {neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.5]}}}
  - {name: b, neck_ratio: ../../data/b.csv, scene: {radius_m: 35.0e-6}, weights: {neck_ratio: 1.0}}
  - {name: c, neck_ratio: ../../data/a.csv, scene: {radius_m: 30.0e-6}, fixed: {}}
absorption: {source: constant, particle1: 0.0, particle2: 0.0}
predict:
  - {name: d, description: a bigger pair, scene: {radius_m: 40.0e-6}}
"""

JOINT = """\
name: joint
material: m
scene:
  chamber_temperature_C: 50.0
  end_time_s: 1.0
  radius_m: 32.0e-6
  laser: {energy_J: 20.0e-6, pulse_duration_s: 0.5, spot_radius_m: 12.0e-6}
contact: {law: kinetic, neck_law: staged}
integration: {fidelity: quasistatic, time_step_s: 1.0e-4, quasistatic: {rtol: 1.0e-6}}
fixed: {emissivity: 0.9}
parameters:
  - {name: viscosity, unit: Pa s, lower: 1.0e3, upper: 1.0e6, scale: log}
  - {name: gain_a, model: laser_gain, unit: "-", lower: 0.5, upper: 5, scale: linear, experiments: [a]}
  - {name: gain_b, model: laser_gain, unit: "-", lower: 0.5, upper: 5, scale: linear, experiments: [b]}
experiments:
  - {name: a, neck_ratio: ../../data/a.csv, temperature: ../../data/t.csv, noise: {}}
  - {name: b, neck_ratio: ../../data/b.csv, scene: {laser_energy_J: 25.0e-6}}
absorption: {source: constant, particle1: 0.4, particle2: 0.35}
"""

DATA = {"a.csv": "time_s,neck_ratio\n0.0,0.01\n0.5,0.1\n1.0,0.2\n",
        "b.csv": "time_s,neck_ratio\n0.0,0.01\n0.4,0.15\n0.9,0.25\n",
        "t.csv": "time_s,temperature_C\n0.0,50.0\n0.5,90.0\n1.0,70.0\n"}



#: sha256 of physics_metadata(case)["case"] of the cases above, as the dict-based loader hashed
#: them before the case became a Case (commit 6caaf16): the refactor keeps every store. A change
#: here changes the store key of every case (a new schema default, another canonical form).
PINNED = {"pooled": "34fb4f5df9ad928a0141b66a5a645eafd60dc0ae93b370d63f63911f0421178e",
          "joint": "41387e01334cc15a39572e5cc18eeb334ce934ab7073aafdcac60dccc607cd47"}


@pytest.fixture
def project(tmp_path, monkeypatch):
    """The cases above, loaded from tmp_path (relative paths, as the workflow loads them)."""
    (tmp_path / "config/materials").mkdir(parents=True)
    (tmp_path / "config/cases").mkdir()
    (tmp_path / "data").mkdir()
    (tmp_path / "config/materials/m.yaml").write_text(MATERIAL)
    for name, text in DATA.items():
        (tmp_path / "data" / name).write_text(text)
    for name, text in (("pooled", POOLED_CASE), ("joint", JOINT)):
        (tmp_path / "config/cases" / f"{name}.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)
    return {name: load_case(Path("config/cases") / f"{name}.yaml") for name in ("pooled", "joint")}


def _digest(case) -> str:
    return hashlib.sha256(physics_metadata(case, None, "mean")["case"].encode()).hexdigest()


def test_a_shipped_pooled_case_has_its_typed_fields():
    case = load_case(POOLED)
    assert isinstance(case, Case) and case.name == "pa12_isothermal_pooled"
    assert [e.name for e in case.experiments] == ["pa12_r25p8", "pa12_r28p9", "pa12_r30p4", "pa12_r32p1"]
    first = case.experiments[0]
    assert first.scene.radius_m == 25.84e-6 and experiment_radius_m(case, first) == 25.84e-6
    assert first.neck_ratio.endswith("pa12_isothermal_r25.8um_neck.csv") and set(first.data) == {"neck_ratio"}
    times, values = first.data["neck_ratio"]
    assert times[1] == 0.517 and values[1] == 0.46  # the file's second row
    assert first.noise["neck_ratio"]["correlation_time_s"] == (0.0, 0.5, 1.0, 2.0, 5.0)
    assert case.material["name"] == "pa12" and case.material["radius_m"] == 125.0e-6
    assert (case.scene.chamber_temperature_C, case.scene.end_time_s, case.scene.heat) == (180.0, 15.0, False)
    assert case.scene.laser is None and case.scene.initial_state == "rest"
    assert (case.contact.law, case.contact.sinter_type, case.contact.softening) == ("mercurydpm_stable",
                                                                                  "viscoelastic", False)
    assert case.contact.neck_law == "pokluda"  # the schema's default
    assert case.integration.max_time_step_s == 1.0 and case.integration.output.rows == 120
    assert case.fixed["stiffness"] == 3.21e-4 and case.absorption.source == "constant"
    fluidity = case.parameters[0]
    assert (fluidity.name, fluidity.model, fluidity.unit, fluidity.lower, fluidity.upper, fluidity.scale) == (
        "fluidity", "fluidity", "1/(Pa s)", 1.0e-3, 100.0, "log")
    pop = case.population
    assert pop.parameter == "fluidity" and pop.model == "fluidity" and pop.spread.upper == 1.5
    assert pop.bound == 6.0 and pop.spread_name == "fluidity_spread"
    assert dict(pop.effects) == {e.name: f"fluidity_effect_{e.name}" for e in case.experiments}
    assert [p.role for p in case.parameters] == [None, None, None, "spread"] + ["effect"] * 4
    assert "sinter_adhesion_ratio" not in case.fixed and case.parameters[2].name == "sinter_adhesion_ratio"
    assert case.parameters[4].experiments == ("pa12_r25p8",) and case.parameters[4].lower == -6.0
    assert case.holdout_experiment is None and case.likelihood == "bayesian"
    assert [(e.name, e.scene.radius_m, e.data) for e in case.predict] == [("pa12_r40p0", 40.0e-6, {})]
    assert case.source_file == str(POOLED) and case.source_files == (str(POOLED),)


def test_a_case_is_immutable():
    case = load_case(POOLED)
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.name = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.scene.end_time_s = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.parameters[0].lower = 1.0
    with pytest.raises(TypeError):
        case.fixed["stiffness"] = 1.0
    with pytest.raises(TypeError):
        case.material["viscosity"]["law"] = "wlf"  # nested blocks too
    with pytest.raises(ValueError, match="read-only"):
        case.experiments[0].data["neck_ratio"][1][0] = 1.0
    with pytest.raises(AttributeError):
        case.experiments.append(case.experiments[0])
    # a mapping given to replace is frozen too
    assert isinstance(replace(case, fixed={"stiffness": 1.0}).fixed, type(case.fixed))
    with pytest.raises(TypeError):
        replace(case, fixed={"stiffness": 1.0}).fixed["stiffness"] = 2.0


def test_derived_cases_leave_the_original_unchanged(project):
    case = load_case(POOLED)
    before = json.dumps(physics_metadata(case, None, "mean"), sort_keys=True)
    restricted = restrict_case(case, ["fluidity"], fidelity="quasistatic")
    assert [p.name for p in restricted.parameters] == ["fluidity"]
    assert restricted.fixed["separation_distance"] == pytest.approx(np.sqrt(1e-9 * 1e-3), rel=1e-12)
    assert restricted.integration.fidelity == "quasistatic"
    shorter = case.with_changes({"scene.end_time_s": 2.0, "fixed.stiffness": 1e-4})
    assert (shorter.scene.end_time_s, shorter.fixed["stiffness"]) == (2.0, 1e-4)
    first = case.experiments[0]
    cut = case.with_experiment(first.with_series("neck_ratio", [0.0, 1.0], [0.0, 0.5]))
    assert list(cut.experiments[0].data["neck_ratio"][0]) == [0.0, 1.0]
    predicted = holdout_case(replace(case, holdout_experiment=case.predict[0]))
    assert [e.name for e in predicted.experiments] == ["pa12_r40p0"]
    assert predicted.population.effects["pa12_r40p0"] == "fluidity_effect_pa12_r40p0"
    # the original is what it was, to the last hashed value
    assert json.dumps(physics_metadata(case, None, "mean"), sort_keys=True) == before
    assert case == load_case(POOLED) and case.experiments[0] is first
    assert case.scene.end_time_s == 15.0 and len(case.parameters) == 8 and case.integration.fidelity == "auto"
    # the held-out pair of a file: its own effect, the trend at its own radius
    pooled = project["pooled"]
    held = holdout_case(pooled)
    assert pooled.holdout_experiment.name == "c" and [e.name for e in pooled.experiments] == ["a", "b"]
    assert held.population.covariate_values["c"] == pytest.approx(0.0, abs=1e-12)  # 30 um: the mean
    assert "c" not in pooled.population.effects and held.parameters[-1].experiments == ("c",)


@pytest.mark.parametrize("change, key, fragment", [
    ({"scene.end_time_s": None}, "scene.end_time_s", "missing key"),
    ({"scene.radius_mm": 1.0}, "scene.radius_mm", "unknown key"),
    ({"contact.softening": "no"}, "contact.softening", "true or false"),
    ({"parameters.0.lower": "small"}, "parameters.0.lower", "a number"),
    ({"parameters.0.name": None}, "parameters.0.name", "missing key"),
    ({"experiments.1.nose": {}}, "experiments.1.nose", "unknown key"),
    ({"experiments.0.scene.radius_m": "big"}, "experiments.0.scene.radius_m", "a number"),
    ({"fixed.stiffness": "stiff"}, "fixed.stiffness", "number"),
    ({"material": "pa12"}, "material", "loaded material"),
    ({"population.spread": None}, "population.spread", "missing key"),
    ({"integration.output.rows": 1.5}, "integration.output.rows", "an integer"),
    ({"experiments.0.name": 3}, "experiments.0.name", "a string"),
])
def test_a_case_built_from_a_bad_mapping_names_the_key(change, key, fragment):
    case = load_case(POOLED)
    with pytest.raises(ConfigError, match=fragment) as err:
        case.with_changes(change)
    assert err.value.key == key and err.value.file == str(POOLED)
    mapping = case.to_mapping()
    del mapping["scene"]
    with pytest.raises(ConfigError) as err:
        Case.from_mapping(mapping, file="in-memory")
    assert (err.value.key, err.value.file) == ("scene", "in-memory")


def test_a_scene_of_another_kind_keeps_its_own_settings():
    mapping = load_case(POOLED).to_mapping()
    mapping["scene"] = {**mapping["scene"], "kind": "three_in_a_row", "radii_m": [1e-5, 2e-5, 3e-5]}
    case = Case.from_mapping(mapping)
    assert case.scene.kind == "three_in_a_row" and case.scene.extra["radii_m"] == (1e-5, 2e-5, 3e-5)
    assert case.to_mapping()["scene"]["radii_m"] == [1e-5, 2e-5, 3e-5]


def test_the_store_content_is_the_dict_loaders(project):
    """physics_metadata hashes Case.to_mapping(): the digests pinned from the dict-based loader, with
    ints kept ints (kc_ratio: 2), empty blocks a file gives kept (fixed: {}, noise: {}) and the
    population's parameters, hold-out and trend resolved as before."""
    for name, case in project.items():
        assert _digest(case) == PINNED[name], name
    joint = project["joint"].to_mapping()
    assert joint["experiments"][0]["noise"] == {} and "noise" not in joint["experiments"][1]
    assert project["pooled"].to_mapping()["fixed"]["kc_ratio"] == 2


def test_a_parameter_without_scale_is_log_scale(project):
    """The schema's default scale, as if given: the same store content."""
    path = Path("config/cases/pooled.yaml")
    text = path.read_text()
    path.write_text(text.replace("upper: 100.0, scale: log}", "upper: 100.0}"))
    assert path.read_text() != text
    case = load_case(path)
    assert case.parameters[0].scale == "log" and _digest(case) == PINNED["pooled"]


def test_every_shipped_case_round_trips_through_its_mapping():
    names = sorted(glob.glob(str(REPO / "config" / "cases" / "*.yaml")))
    assert len(names) >= 30
    for path in names:
        case = load_case(path)
        again = Case.from_mapping(case.to_mapping())
        assert again == case, path
        assert _digest(again) == _digest(case), path
