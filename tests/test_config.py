"""Configuration: every shipped file validates; bad files fail with file, key and value named."""

from pathlib import Path
import json
import shutil

import numpy as np
import pytest
import yaml

from sintercal.config import load_case, load_material
from sintercal.config.parameters import parameter_names
from sintercal.errors import ConfigError

MATERIALS = Path(__file__).resolve().parents[1] / "config" / "materials"

CASES = ["pa12_isothermal", "pa12_e192", "ps_e19", "ps_e21", "ps_e23", "ps_e25", "ps_e27"]


@pytest.mark.parametrize("name", CASES)
def test_shipped_cases_validate(repo_root, name):
    case = load_case(repo_root / f"config/cases/{name}.yaml")
    assert case.name == name
    for exp in case.experiments:
        assert "neck_ratio" in exp.data


def test_materials_are_si(repo_root):
    pa12, ps = load_material("pa12", MATERIALS), load_material("ps", MATERIALS)
    assert pa12["radius_m"] == 125e-6 and ps["radius_m"] == 60e-6
    assert pa12["youngs_modulus_Pa"] == 1.65e9  # '1.65e9' in YAML is a float, not a string
    assert pa12["melting_temperature_K"] == pytest.approx(453.15)


def test_schema_enum_matches_registry(repo_root):
    schema = json.loads((repo_root / "src/sintercal/schemas/case.schema.json").read_text())
    assert schema["properties"]["fixed"]["propertyNames"]["enum"] == parameter_names()


def test_initial_neck_follows_the_experiment(repo_root):
    for name in CASES[1:]:
        case = load_case(repo_root / f"config/cases/{name}.yaml")
        first = case.experiments[0].data["neck_ratio"][1][0]
        assert case.fixed["initial_neck_ratio"] == pytest.approx(first, abs=1e-9)


@pytest.fixture
def case_copy(repo_root, tmp_path):
    """A writable copy of the project's config/ and data/experimental/; returns pa12_e192.yaml's path."""
    shutil.copytree(repo_root / "config", tmp_path / "config")
    shutil.copytree(repo_root / "data/experimental", tmp_path / "data/experimental")
    return tmp_path / "config/cases/pa12_e192.yaml"


def _edit(path, fn):
    doc = yaml.safe_load(path.read_text())
    fn(doc)
    path.write_text(yaml.safe_dump(doc))


@pytest.mark.parametrize("edit, key, fragment", [
    (lambda d: d["scene"].update(radius_mm=1.0), "scene.radius_mm", "unknown key"),
    (lambda d: d["contact"].update(law="hertz"), "contact.law", "hertz"),
    (lambda d: d["scene"].update(end_time_s=-1.0), "scene.end_time_s", "-1.0"),
    (lambda d: d["scene"].update(radius_m=0.0), "scene.radius_m", "0.0"),
    (lambda d: d["fixed"].update(stiffness=-1e-3), "fixed.stiffness", "non-negative"),
    (lambda d: d["fixed"].update(restitution=1.5), "fixed.restitution", "(0, 1]"),
    (lambda d: d["fixed"].update(stiffnes=1e-3), "fixed", "stiffnes"),
    (lambda d: d["parameters"][0].update(lower=1.0, upper=0.5), "parameters.0.lower", "lower < upper"),
    (lambda d: d["parameters"][0].update(unit="1/Pa"), "parameters.0.unit", "1/(Pa s)"),
    (lambda d: d["parameters"].append(dict(d["parameters"][0])), "parameters.7.name", "twice"),
    (lambda d: d.update(material="pb"), "material", "unknown material"),
    # the trace's seed derives from the workflow's root seed: a case's own would be ignored
    (lambda d: d["absorption"].update(seed=3), "absorption.seed", "unknown key"),
    # a misspelt series under noise or weights would leave the series at the default noise or weight
    (lambda d: d["experiments"][0]["noise"].update(temperatures=d["experiments"][0]["noise"].pop("temperature")),
     "experiments.0.noise.temperatures", "neck_ratio, temperature"),
    (lambda d: d["experiments"][0].update(weights={"neck": 0.0}), "experiments.0.weights.neck",
     "no measured series 'neck'"),
])
def test_bad_case_names_file_and_key(case_copy, edit, key, fragment):
    _edit(case_copy, edit)
    with pytest.raises(ConfigError) as err:
        load_case(case_copy)
    message = str(err.value)
    assert str(case_copy) in message
    assert key in message
    assert fragment in message


def test_missing_and_malformed_data_files(case_copy):
    (case_copy.parents[2] / "data/experimental/pa12_e192_neck.csv").unlink()
    with pytest.raises(ConfigError, match="pa12_e192_neck.csv.*not found"):
        load_case(case_copy)
    (case_copy.parents[2] / "data/experimental/pa12_e192_neck.csv").write_text("time_s,neck_ratio\n0.0,0.1\n0.5,abc\n")
    with pytest.raises(ConfigError, match=r"neck_ratio.*value .abc.: non-numeric entry in data row 2"):
        load_case(case_copy)
    (case_copy.parents[2] / "data/experimental/pa12_e192_neck.csv").write_text("time_s,neck_ratio\n0.0,0.1\n0.5,0.2\n0.4,0.3\n")
    with pytest.raises(ConfigError, match="increase strictly"):
        load_case(case_copy)
    (case_copy.parents[2] / "data/experimental/pa12_e192_neck.csv").write_text("time_s,neck_ratio\n0.0,0.1\n0.5,nan\n")
    with pytest.raises(ConfigError, match="non-finite"):
        load_case(case_copy)


def test_invalid_yaml(tmp_path):
    bad = tmp_path / "x.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_case(bad)


def test_joint_ps_case_gives_each_experiment_its_energy_neck_and_c1(repo_root):
    from sintercal.engine import build_scene, model_values

    case = load_case(repo_root / "config/cases/ps_joint.yaml")
    table = (0.0, 1.0, [0.4, 0.4], [0.4, 0.4])
    values = {p.name: float(i + 1) for i, p in enumerate(case.parameters)}
    for energy, exp in zip((19, 21, 23, 25, 27), case.experiments):
        scene = build_scene(case, experiment=exp.name, absorption=table)
        assert scene.laser_energy_J == pytest.approx(energy * 1e-6)
        first = exp.data["neck_ratio"][1][0]
        assert scene.base["initial_neck_ratio"] == pytest.approx(first)
        mapped = model_values(case, values, exp.name)
        assert mapped["fluidity"] == values[f"fluidity_e{energy}"]  # its own C1 only
        assert mapped["surface_tension"] == values["surface_tension"]  # shared


def test_a_parameter_the_contact_law_never_reads_is_refused(case_copy):
    """pa12_e192 runs a spring law (mercurydpm_stable), which never reads a viscosity: calibrated,
    it would keep its prior as its posterior and show in table5 like a result."""
    from sintercal.problem import BatchModel

    table = (0.0, 0.05, np.full(12, 0.3), np.full(12, 0.3))
    BatchModel(load_case(case_copy), table)  # as shipped: every calibrated parameter is read
    _edit(case_copy, lambda d: d["parameters"].append(
        {"name": "viscosity", "unit": "Pa s", "lower": 1e3, "upper": 1e6, "scale": "log"}))
    case = load_case(case_copy)
    with pytest.raises(ConfigError) as err:
        BatchModel(case, table)
    message = str(err.value)
    assert str(case_copy) in message and f"parameters.{len(case.parameters) - 1}.name" in message
    assert "'mercurydpm_stable' never reads model parameter 'viscosity'" in message


def test_a_parameter_of_other_experiments_is_not_refused_where_they_are_absent(repo_root):
    """ps_joint calibrates one fluidity per energy: checked on one experiment's scene alone, the
    other energies' fluidities reach no scene of it and are no reason to refuse the case."""
    from sintercal.engine import build_scene
    from sintercal.scenes.pair import refuse_unread_parameters

    case = load_case(repo_root / "config/cases/ps_joint.yaml")
    table = (0.0, 0.05, np.full(12, 0.3), np.full(12, 0.3))
    refuse_unread_parameters(case, {"ps_e19": build_scene(case, experiment="ps_e19", absorption=table)})


def test_messages_show_numbers_as_numbers(repo_root):
    """A numpy scalar in a message reads as the number (-0.5, nan), not as np.float64(-0.5)."""
    from sintercal.engine import build_scene
    from sintercal.errors import InputError

    err = ConfigError("non-finite value in row 3", file="f.csv", key="neck_ratio", value=np.float64("nan"))
    assert "value nan" in str(err) and "np.float64" not in str(err)
    case = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    with pytest.raises(InputError) as bad:
        build_scene(case).matrix({"emissivity": np.array([-0.5])}, 1)
    assert "must be >= 0, got -0.5" in str(bad.value) and "np.float64" not in str(bad.value)
