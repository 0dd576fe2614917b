"""Bad input and damaged files a user tried: each is refused with the file, key and value named
(never a traceback, never a silent wrong result)."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from sintercal.config import load_case, load_yaml
from sintercal.config.experiments import MAX_DATA_ROWS
from sintercal.config.loader import MAX_YAML_ALIASES, MAX_YAML_BYTES
from sintercal.errors import ConfigError


@pytest.fixture
def project(repo_root, tmp_path):
    """A copy of the project's config/ and data/experimental/ outside the source tree."""
    shutil.copytree(repo_root / "config", tmp_path / "config")
    shutil.copytree(repo_root / "data/experimental", tmp_path / "data/experimental")
    return tmp_path


def _refusal(call, *args, match=None) -> str:
    """The message of the ConfigError that ``call(*args)`` raises."""
    with pytest.raises(ConfigError, match=match) as err:
        call(*args)
    return str(err.value)


def _replace(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


# ------------------------------------------------------------------ YAML: bombs, size, duplicates


def test_yaml_alias_bomb_is_refused_before_it_expands(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for level in range(1, 10):  # 9 levels of 9 aliases: 9^10 leaves once expanded
        refs = ", ".join([f"*a{level - 1}"] * 9)
        lines.append(f"a{level}: &a{level} [{refs}]")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match="aliases") as err:
        load_yaml(bomb)
    assert str(bomb) in str(err.value)


def test_yaml_aliases_that_expand_too_far_are_refused_below_the_alias_count(tmp_path):
    # 4 levels of 12 aliases: 48 aliases (allowed), 12^4 * 12 leaves (too many)
    lines = ["a0: &a0 [" + ", ".join(["x"] * 12) + "]"]
    for level in range(1, 5):
        lines.append(f"a{level}: &a{level} [" + ", ".join([f"*a{level - 1}"] * 12) + "]")
    path = tmp_path / "wide.yaml"
    path.write_text("\n".join(lines) + "\n")
    assert 4 * 12 <= MAX_YAML_ALIASES
    with pytest.raises(ConfigError, match="expand to") as err:
        load_yaml(path)
    assert str(path) in str(err.value)


def test_a_few_yaml_aliases_still_load(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("box: &box {lower: 1.0, upper: 2.0}\nother: *box\nmerged: {<<: *box, upper: 3.0}\n")
    assert load_yaml(path) == {"box": {"lower": 1.0, "upper": 2.0}, "other": {"lower": 1.0, "upper": 2.0},
                               "merged": {"lower": 1.0, "upper": 3.0}}


def test_huge_yaml_file_is_refused_by_its_size(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("a: 1\n" + "# padding\n" * (MAX_YAML_BYTES // 10 + 1))
    with pytest.raises(ConfigError, match="1 MiB") as err:
        load_yaml(path)
    assert str(path) in str(err.value)


def test_duplicate_key_in_a_case_names_file_key_and_line(project):
    case_file = project / "config/cases/ps_e19.yaml"
    _replace(case_file, "  end_time_s: 2.5                   # s, end of the temperature series\n",
             "  end_time_s: 2.5\n  end_time_s: 9.0\n")
    text = case_file.read_text().splitlines()
    second = [i + 1 for i, line in enumerate(text) if "end_time_s" in line][1]
    message = _refusal(load_case, case_file)
    assert str(case_file) in message and "key 'end_time_s'" in message
    assert f"duplicate key on line {second}" in message


def test_duplicate_top_level_list_is_refused(project):
    case_file = project / "config/cases/ps_e19.yaml"
    case_file.write_text(case_file.read_text() + "parameters: []\n")
    with pytest.raises(ConfigError, match="duplicate key") as err:
        load_case(case_file)
    assert "key 'parameters'" in str(err.value)


def test_duplicate_key_in_a_material_is_refused(project):
    material = project / "config/materials/ps.yaml"
    material.write_text(material.read_text() + "radius_m: 30.0e-6\n")
    with pytest.raises(ConfigError, match="duplicate key") as err:
        load_case(project / "config/cases/ps_e19.yaml")
    assert "ps.yaml" in str(err.value) and "radius_m" in str(err.value)


# ------------------------------------------------------------------ data files


def test_data_file_with_a_million_rows_is_refused_naming_file_key_and_count(project):
    data = project / "data/experimental/ps_e19_neck.csv"
    t = np.linspace(0.0, 2.0, 1_000_000)
    with data.open("w") as f:
        f.write("time_s,neck_ratio\n")
        np.savetxt(f, np.column_stack([t, np.full_like(t, 0.2)]), fmt="%.6g", delimiter=",")
    with pytest.raises(ConfigError, match="bytes") as err:
        load_case(project / "config/cases/ps_e19.yaml")
    assert str(data.resolve()) in str(err.value)


def test_data_file_over_the_row_limit_is_refused_naming_the_count(project):
    data = project / "data/experimental/ps_e19_neck.csv"
    n = MAX_DATA_ROWS + 1
    t = np.linspace(0.0, 2.0, n)
    with data.open("w") as f:
        f.write("time_s,neck_ratio\n")
        np.savetxt(f, np.column_stack([t, np.full_like(t, 0.2)]), fmt="%.8g", delimiter=",")
    message = _refusal(load_case, project / "config/cases/ps_e19.yaml")
    assert str(data.resolve()) in message and "key 'neck_ratio'" in message and f"{n} rows" in message


def test_a_system_file_as_data_is_refused_without_echoing_it(project, tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n1,2\n")
    case_file = project / "config/cases/ps_e19.yaml"
    _replace(case_file, "../../data/experimental/ps_e19_neck.csv", str(secret))
    with pytest.raises(ConfigError, match="not a header") as err:
        load_case(case_file)
    assert "root:x" not in str(err.value)
    _replace(case_file, str(secret), "/etc/passwd")
    with pytest.raises(ConfigError, match=r"\*\.csv") as err:
        load_case(case_file)
    assert "/etc/passwd" in str(err.value) and "root:" not in str(err.value)


# ------------------------------------------------------------------ schema-valid values out of range

#: the PS neck series' noise block as shipped
NECK_NOISE = "neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}"


@pytest.mark.parametrize("sigma", ["1.0e-300", "1.0e+300"])
def test_noise_sigma_out_of_range_names_file_and_key(project, sigma):
    from sintercal.problem import observations_from_case

    case_file = project / "config/cases/ps_e19.yaml"
    _replace(case_file, NECK_NOISE, f"neck_ratio: {{kind: fixed, sigma: {sigma}}}")
    case = load_case(case_file)  # schema-valid: sigma > 0
    message = _refusal(observations_from_case, case, match="must lie in")
    assert str(case_file) in message and "key 'experiments.0.noise.neck_ratio.sigma'" in message
    assert f"value {float(sigma)!r}" in message


def test_noise_sigma_within_range_is_accepted(project):
    from sintercal.problem import observations_from_case

    case_file = project / "config/cases/ps_e19.yaml"
    _replace(case_file, NECK_NOISE, "neck_ratio: {kind: fixed, sigma: 0.005}")
    obs = observations_from_case(load_case(case_file))
    assert obs.experiments[0].noise.sigma == 0.005


def test_seed_beyond_int63_is_refused_by_the_workflow_schema_and_the_seed_code(repo_root):
    import yaml

    from sintercal.config.check import config_errors
    from sintercal.io.seeds import MAX_SEED, case_seed

    schema = repo_root / "workflow/schemas/config.schema.yaml"
    config = yaml.safe_load((repo_root / "config/config.yaml").read_text())
    assert config_errors({**config, "seed": MAX_SEED}, schema) == []
    problems = config_errors({**config, "seed": 1180591620717411303424}, schema)
    assert len(problems) == 1 and problems[0].startswith("key 'seed'")
    with pytest.raises(ConfigError, match=r"key 'seed'.*1180591620717411303424"):
        case_seed(1180591620717411303424, "ps_e19")
    assert 0 <= case_seed(MAX_SEED, "ps_e19") < 2**31


# ------------------------------------------------------------------ calibration store: edited, damaged

SETTINGS = {"likelihood": "grainlearning", "n_samples": 30, "max_num_components": 2}


@pytest.fixture(scope="module")
def toy():
    import sys

    sys.path.insert(0, str(Path(__file__).parent / "data" / "calibration"))
    import toy as module

    return module


@pytest.fixture
def store(toy, tmp_path):
    """A finished three-iteration store of the toy problem, and a function that resumes it."""
    from sintercal.calibration import IterativeFilter

    def resume(iterations=3):
        return IterativeFilter(toy.space(), toy.observations(), SETTINGS, seed=7).run(
            toy.model, iterations, store=path)

    path = tmp_path / "store"
    resume()
    return path, resume


def test_an_iteration_file_copied_over_another_is_refused(store):
    from sintercal.errors import StoreError

    path, resume = store
    shutil.copy(path / "iteration_001.h5", path / "iteration_002.h5")
    with pytest.raises(StoreError) as err:
        resume()
    message = str(err.value)
    assert str(path / "iteration_002.h5") in message and "holds iteration 1, not 2" in message
    assert "delete" in message


@pytest.mark.parametrize("dataset", ["simulations/toy/curves", "analysis/log_likelihood", "params"])
def test_an_iteration_edited_with_h5py_is_refused_naming_the_file(store, dataset):
    import h5py

    from sintercal.errors import StoreError

    path, resume = store
    with h5py.File(path / "iteration_001.h5", "a") as f:
        ds = f[f"iterations/001/{dataset}"]
        ds[...] = ds[()] * 1.5
    with pytest.raises(StoreError, match="does not match the checksum") as err:
        resume()
    assert str(path / "iteration_001.h5") in str(err.value)


def test_an_untouched_store_resumes_and_its_checksums_verify(store):
    from sintercal.calibration.store import DirectoryStore

    path, resume = store
    records = resume(4)  # reads 0-2 back (verifying each), runs one more
    assert [r.iteration for r in DirectoryStore(path).read()] == [0, 1, 2, 3, 4]
    assert records[3].analysed


@pytest.mark.parametrize("damage", ["garbage", "empty"])
def test_a_damaged_run_h5_names_the_path_and_what_to_do(store, damage):
    from sintercal.errors import StoreError

    path, resume = store
    (path / "run.h5").write_bytes(b"not an HDF5 file\n" * 8 if damage == "garbage" else b"")
    with pytest.raises(StoreError) as err:
        resume()
    message = str(err.value)
    assert str(path / "run.h5") in message and "delete" in message and str(path) in message


def test_a_damaged_step_file_names_its_path(tmp_path):
    from sintercal.calibration import read_records
    from sintercal.errors import StoreError

    bad = tmp_path / "iteration_000.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 40)
    with pytest.raises(StoreError, match="not a readable HDF5 file") as err:
        read_records(bad)
    assert str(bad) in str(err.value)


# ------------------------------------------------------------------ command line


def _refuse_computation(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("computed before the arguments were checked")

    for target in ("sintercal.io.absorption.absorption_table", "sintercal.engine.simulate",
                   "sintercal.optics.fit.absorption_fit_for_material", "sintercal.optics.tracer.trace_doublet"):
        monkeypatch.setattr(target, refuse)


def test_help_texts_are_plain_text(capsys):
    from sintercal.cli import COMMANDS, main

    for argv in (["--help"], *([name.replace("_", "-"), "--help"] for name in COMMANDS)):
        with pytest.raises(SystemExit):
            main(argv)
        text = capsys.readouterr().out
        assert "usage: sintercal" in text
        assert "``" not in text and ":mod:" not in text, argv
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "The sintercal command line." in capsys.readouterr().out


@pytest.mark.parametrize("param", ["fluidity=1e9", "emissivity=0.05"])
def test_simulate_refuses_a_value_outside_the_box_naming_it(repo_root, tmp_path, capsys, monkeypatch, param):
    from sintercal.cli import main

    _refuse_computation(monkeypatch)
    case = repo_root / "config/cases/ps_e19.yaml"
    assert main(["simulate", str(case), "--param", param, "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    name = param.split("=")[0]
    assert f"--param: {name} = {float(param.split('=')[1])!r} lies outside the case's box" in err
    box = {"fluidity": "[0.001, 200.0] 1/(Pa s)", "emissivity": "[0.1, 1.0] -"}[name]
    assert box in err and str(case) in err and "--allow-outside-box" in err


def test_simulate_outside_the_box_needs_the_flag_and_physics_still_holds(repo_root, tmp_path, capsys, monkeypatch):
    from sintercal.cli import main

    calls = []
    monkeypatch.setattr("sintercal.io.absorption.absorption_table", lambda case, *a, **k: calls.append(1) or
                        (0.0, 1.0, np.full(2, 0.3), np.full(2, 0.3)))

    def stop(*args, **kwargs):  # reaching the engine is the point: stop there
        raise SystemExit("simulated")

    monkeypatch.setattr("sintercal.engine.simulate", stop)
    case, out = str(repo_root / "config/cases/ps_e19.yaml"), str(tmp_path / "o.csv")
    with pytest.raises(SystemExit, match="simulated"):
        main(["simulate", case, "--param", "fluidity=1e3", "--allow-outside-box", "--out", out])
    assert calls == [1]
    for flags in ([], ["--allow-outside-box"]):  # emissivity 5: impossible, box or not
        assert main(["simulate", case, "--param", "emissivity=5", *flags, "--out", out]) == 2
        assert "emissivity must lie in [0, 1], got 5.0" in capsys.readouterr().err


def test_simulate_refuses_an_oversized_batch_before_simulating(repo_root, tmp_path, capsys, monkeypatch):
    from sintercal.cli import main
    from sintercal.commands.simulate import MAX_BATCH_ROWS

    _refuse_computation(monkeypatch)
    rows = tmp_path / "rows.csv"
    n = MAX_BATCH_ROWS + 1
    rows.write_text("fluidity,separation_distance\n" + "0.1,1e-7\n" * n)
    case = str(repo_root / "config/cases/pa12_isothermal.yaml")
    assert main(["simulate", case, "--params-csv", str(rows), "--out", str(tmp_path / "o.csv")]) == 2
    assert f"{n} rows, more than {MAX_BATCH_ROWS}" in capsys.readouterr().err


def test_raytrace_refuses_too_many_rays_before_allocating(tmp_path, capsys, repo_root, monkeypatch):
    from sintercal.cli import main
    from sintercal.optics.tracer import MAX_RAYS

    monkeypatch.chdir(repo_root)
    rc = main(["raytrace", "--material", "ps", "--rays", "100000000000", "--overlap", "0.1",
               "--out", str(tmp_path / "r.csv")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "n_rays = 100000000000 is invalid" in err and str(MAX_RAYS) in err


@pytest.mark.parametrize("option, name, message", [
    ("--plot", "p.txt", "ending in .png"),
    ("--out-h5", "nonexistent/x.h5", "does not exist"),
    ("--out-csv", "nonexistent/x.csv", "does not exist"),
])
def test_absorption_fit_checks_its_outputs_before_tracing(tmp_path, capsys, repo_root, monkeypatch, option, name,
                                                          message):
    from sintercal.cli import main

    _refuse_computation(monkeypatch)
    monkeypatch.chdir(repo_root)
    path = tmp_path / name
    assert main(["absorption-fit", "--material", "ps", "--rays", "100", option, str(path)]) == 2
    err = capsys.readouterr().err
    assert option in err and message in err
    assert not path.parent.exists() or path.parent == tmp_path


def test_absorption_table_log_does_not_claim_to_trace(repo_root, caplog, tmp_path, monkeypatch):
    """Fitting a table logs that it fits; only the trace itself (not a cached one) says 'tracing'."""
    from sintercal.io import absorption

    monkeypatch.setenv("SINTERCAL_CACHE", str(tmp_path))
    case = load_case(repo_root / "config/cases/ps_e19.yaml")

    def cached(spec):  # stands in for a trace read from the cache
        raise SystemExit("trace from the cache")

    monkeypatch.setattr(absorption, "traced_sweep", cached)
    with caplog.at_level("INFO", logger=absorption.log.name), pytest.raises(SystemExit):
        absorption.absorption_table(case, {"n_rays": 200, "check_convergence": False})
    assert "fitting one" in caplog.text and "tracing" not in caplog.text


# ------------------------------------------------------------------ files a user expects


def test_license_and_citation_match_the_package(repo_root):
    import tomllib

    import yaml

    project = tomllib.loads((repo_root / "pyproject.toml").read_text())["project"]
    assert project["license"]["text"] == "BSD-3-Clause"
    license_text = (repo_root / "LICENSE").read_text()
    assert license_text.startswith("BSD 3-Clause License") and "the sintercal developers" in license_text
    citation = yaml.safe_load((repo_root / "CITATION.cff").read_text())
    assert citation["license"] == "BSD-3-Clause" and citation["version"] == project["version"]
    (paper,) = citation["references"]
    assert paper["title"] == "Contact rheological DEM model for visco-elastic powders during laser sintering"
    assert [a["family-names"] for a in paper["authors"]] == ["Alvarez", "Nijkamp", "Cheng", "Luding", "Weinhart"]


# ------------------------------------------------------------------ smaller trials


def test_an_infinite_upper_bound_is_reported_on_upper(project):
    case_file = project / "config/cases/ps_e19.yaml"
    _replace(case_file, "lower: 100.0, upper: 1000.0", "lower: 100.0, upper: .inf")
    message = _refusal(load_case, case_file, match="finite")
    assert "key 'parameters.3.upper'" in message and "value inf" in message


def test_case_schema_enums_list_each_name_once(repo_root):
    import json

    def enums(node):
        if isinstance(node, dict):
            if isinstance(node.get("enum"), list):
                yield node["enum"]
            for value in node.values():
                yield from enums(value)
        elif isinstance(node, list):
            for value in node:
                yield from enums(value)

    schema = json.loads((repo_root / "src/sintercal/schemas/case.schema.json").read_text())
    found = list(enums(schema))
    assert any("neck_heating" in e for e in found)
    assert [e for e in found if len(e) != len(set(e))] == []


def test_a_batch_write_cut_short_leaves_no_temporary_file(tmp_path, monkeypatch):
    import h5py

    from sintercal.io.batch import write_batch

    def full_disk(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(h5py.Group, "create_dataset", full_disk)
    with pytest.raises(OSError, match="No space"):
        write_batch(tmp_path / "dem_003.h5", case="c", iteration=3, batch=0, rows=slice(0, 1),
                    samples=np.zeros((1, 1)), names=["a"], units=["m"], runs={})
    assert list(tmp_path.iterdir()) == []
