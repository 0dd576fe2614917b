"""One absorption path: the traced table is computed once per tracer setting, cached, and required."""

import json
import logging

import h5py
import numpy as np
import pandas as pd
import pytest
import yaml

import sintercal.io.absorption as absorption
from sintercal.config import load_case, uses_traced_absorption
from sintercal.engine import build_scene
from sintercal.errors import InputError
from sintercal.io.seeds import job_seed

SMALL = {"n_rays": 256, "check_convergence": False}  # a cheap trace: the cache, not the curve, is tested


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SINTERCAL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def ps_e23(repo_root):
    return load_case(repo_root / "config/cases/ps_e23.yaml")


def test_one_decision_which_cases_use_the_trace(repo_root):
    uses = {p.stem: uses_traced_absorption(load_case(p)) for p in sorted((repo_root / "config/cases").glob("*.yaml"))}
    isothermal = [name for name in uses if "isothermal" in name]
    assert isothermal and not any(uses.pop(name) for name in isothermal)  # no laser
    assert all(uses.values()), uses  # every laser case of the repository traces its material


def test_build_scene_requires_the_table(ps_e23):
    with pytest.raises(InputError, match="ray-traced absorption"):
        build_scene(ps_e23)


def test_traced_once_then_read_back(ps_e23, cache, monkeypatch):
    calls = []
    sweep = absorption.sweep_spec
    monkeypatch.setattr(absorption, "sweep_spec", lambda spec: calls.append(spec) or sweep(spec))
    first = absorption.absorption_table(ps_e23, SMALL)
    second = absorption.absorption_table(ps_e23, SMALL)
    assert len(calls) == 1
    spec = absorption.case_trace_spec(ps_e23, SMALL)
    path = absorption.cache_path(spec)
    assert path.is_relative_to(cache) and path.parent.name == absorption.trace_key(spec)
    # the fit and the trace it came from; no temporary left
    assert sorted(p.name for p in path.parent.iterdir()) == ["absorption_fit.h5", "raytrace.h5"]
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    r0, dr, e1, e2 = first
    assert r0 == pytest.approx(-1 / 3, abs=1e-12)  # beam-miss limit -R_L/R of PS (spot R/3)
    assert dr == pytest.approx((1 - r0) / 2000) and e1.size == 2001
    assert e1[0] == 0.0 and 0.1 < e1[-1] < 0.5  # nothing absorbed where the beam misses
    with h5py.File(path) as f:  # the pipeline's absorption_fit.h5 layout, plus its spec
        assert {"curve", "fit", "table"} <= set(f) and json.loads(f.attrs["trace_spec"]) == spec
    # another tracer setting is another entry
    absorption.absorption_table(ps_e23, dict(SMALL, n_rays=300))
    assert len(calls) == 2


def test_unreadable_entry_is_traced_again(ps_e23, cache, caplog):
    table = absorption.absorption_table(ps_e23, SMALL)
    path = absorption.cache_path(absorption.case_trace_spec(ps_e23, SMALL))
    path.write_bytes(path.read_bytes()[:1000])  # a truncated file
    with caplog.at_level(logging.WARNING):
        again = absorption.absorption_table(ps_e23, SMALL)
    assert "unreadable cached table" in caplog.text and str(path) in caplog.text
    np.testing.assert_array_equal(again[2], table[2])


def test_pipeline_job_file_gives_the_same_table(ps_e23, cache, tmp_path):
    """The pipeline's absorption job (sweep, fit, write) and the cache give one table."""
    spec = absorption.case_trace_spec(ps_e23, SMALL)
    fit, table, source = absorption.fit_sweep(absorption.sweep_spec(spec), spec["table_points"])
    absorption.write_absorption(tmp_path / "absorption_fit.h5", tmp_path / "absorption_fit.csv", fit, table, source)
    from_job = absorption.engine_absorption(ps_e23, tmp_path / "absorption_fit.h5")
    cached = absorption.absorption_table(ps_e23, SMALL)
    assert from_job[:2] == cached[:2]
    np.testing.assert_array_equal(from_job[2], cached[2])
    np.testing.assert_array_equal(from_job[3], cached[3])


def test_command_line_traces_as_the_default_pipeline(repo_root, ps_e23):
    """Without a config, the spec is the one the default config/config.yaml gives the pipeline."""
    schema = yaml.safe_load((repo_root / "workflow/schemas/config.schema.yaml").read_text())
    defaults = {k: v["default"] for k, v in schema["properties"]["raytrace"]["properties"].items()}
    assert absorption.RAYTRACE_DEFAULTS == defaults
    config = yaml.safe_load((repo_root / "config/config.yaml").read_text())
    assert config["seed"] == absorption.DEFAULT_ROOT_SEED
    raytrace = {**defaults, **config["raytrace"]}
    expected = absorption.trace_spec(ps_e23, raytrace, job_seed(config["seed"], "ps", "raytrace"),
                                     raytrace["table_points"])
    assert absorption.case_trace_spec(ps_e23) == expected
    assert absorption.case_trace_spec(ps_e23, config["raytrace"], config["seed"]) == expected


def test_no_table_for_cases_without_trace(repo_root, cache):
    case = load_case(repo_root / "config/cases/pa12_isothermal.yaml")
    assert absorption.absorption_table(case) is None
    assert not cache.exists()


def test_constant_source_needs_no_table(ps_e23):
    case = ps_e23.with_changes({"absorption": {"source": "constant", "particle1": 0.3, "particle2": 0.25}})
    assert not uses_traced_absorption(case)
    scene = build_scene(case)
    assert scene.absorption[2][0] == 0.3 and scene.absorption[3][0] == 0.25


def test_interrupted_write_leaves_no_entry(ps_e23, cache, monkeypatch):
    """The entry appears only complete: a write that fails half-way leaves neither it nor a temporary."""
    write = absorption._write_absorption_h5

    def half_then_fail(path, *args):
        write(path, *args)
        with open(path, "r+b") as f:
            f.truncate(1000)
        raise OSError("disk full")

    monkeypatch.setattr(absorption, "_write_absorption_h5", half_then_fail)
    table = absorption.absorption_table(ps_e23, SMALL)  # still returned, from memory
    path = absorption.cache_path(absorption.case_trace_spec(ps_e23, SMALL))
    assert not path.exists() and [p.name for p in path.parent.iterdir()] == ["raytrace.h5"]
    assert table[2].size == 2001 and table[2][0] == 0.0


def test_cached_trace_is_the_trace_until_the_tracer_changes(ps_e23, cache, monkeypatch):
    """The pipeline's absorption job reads a machine's cached trace instead of tracing again: the
    same sweep to the bit, attributes included; a different tracer source traces again."""
    calls = []
    sweep = absorption.sweep_spec
    monkeypatch.setattr(absorption, "sweep_spec", lambda spec: calls.append(spec) or sweep(spec))
    spec = absorption.case_trace_spec(ps_e23, SMALL)
    first = absorption.traced_sweep(spec)
    again = absorption.traced_sweep(spec)
    assert len(calls) == 1
    pd.testing.assert_frame_equal(first, again, check_exact=True)
    assert again.attrs == first.attrs
    monkeypatch.setattr(absorption, "optics_fingerprint", lambda: "another tracer")
    absorption.traced_sweep(spec)
    assert len(calls) == 2
