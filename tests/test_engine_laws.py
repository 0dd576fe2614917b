"""The contact-law registry (docs/engine.md, "Adding a contact law"): one record per law that the
schema, the CLI, simulate and the warm-up read, and one parameter layout for every law."""

import json

import numpy as np
import pytest

from sintercal.config import load_case
from sintercal.engine import build_scene, simulate
from sintercal.engine import layout as L
from sintercal.engine.kinetic import N_COLUMNS, THETA0, theta_of_neck_ratio
from sintercal.engine.laws import CONTACT_LAWS, FIDELITIES, contact_law, kernel_groups
from sintercal.errors import SintercalError

TABLE = (0.0, 1.0, np.full(2, 0.3), np.full(2, 0.3))


def test_schema_law_enum_is_the_registry(repo_root):
    schema = json.loads((repo_root / "src/sintercal/schemas/case.schema.json").read_text())
    assert schema["properties"]["contact"]["properties"]["law"]["enum"] == list(CONTACT_LAWS)


def test_cli_law_choices_are_the_registry():
    import argparse

    from sintercal.commands import simulate as cmd

    sub = argparse.ArgumentParser().add_subparsers()
    cmd.register(sub)
    parser = sub.choices["simulate"]
    law = next(a for a in parser._actions if a.dest == "law")
    assert sorted(law.choices) == sorted(CONTACT_LAWS)


def test_every_law_runs_every_fidelity_it_may_be_asked_for():
    for law in CONTACT_LAWS.values():
        assert set(law.fidelity) == set(FIDELITIES)
        for asked in FIDELITIES:
            assert law.fidelity[asked] in law.groups and kernel_groups(law.name, asked)
    assert kernel_groups("mercurydpm", "auto") == ("dynamic",)  # the parity law runs dynamic only
    assert kernel_groups("paper", "auto") == ("quasistatic", "dynamic")
    assert kernel_groups("kinetic", "dynamic") == ("kinetic",)
    with pytest.raises(SintercalError, match="unknown contact law 'hertz'"):
        contact_law("hertz")


def test_one_layout_shared_columns_equal_for_every_law(repo_root):
    """The kinetic law's matrix is the shared columns plus its own block: the shared columns are
    the very ones the spring laws run on, and the laser power is packed once (gain and E_in/t_L)."""
    case = load_case(repo_root / "config/cases/ps_e23_kinetic.yaml")
    scene = build_scene(case, absorption=TABLE)
    values = {"laser_gain": np.array([0.5, 2.0]), "initial_neck_ratio": np.array([0.2, 0.3])}
    kin = scene.matrix(values, law="kinetic")
    spring = scene.matrix(values, law="paper")
    assert kin.shape == (2, L.N_PARAMS + N_COLUMNS) and spring.shape == (2, L.N_PARAMS)
    shared = [c for c in range(L.N_PARAMS) if c != L.PLASTIC0]  # the spring laws' start state
    np.testing.assert_array_equal(kin[:, shared], spring[:, shared])
    np.testing.assert_array_equal(kin[:, L.LASER_GAIN], [0.5, 2.0])
    assert np.all(kin[:, L.LASER_ENERGY] == scene.laser_energy_J) and scene.laser_energy_J > 0
    np.testing.assert_array_equal(kin[:, THETA0], theta_of_neck_ratio([0.2, 0.3]))


def test_law_override_reports_the_law_that_ran(repo_root):
    case = load_case(repo_root / "config/cases/ps_e23.yaml")
    scene = build_scene(case, absorption=TABLE)
    res = simulate(scene, n=1, law="kinetic", fidelity="dynamic")
    assert (res.law, res.fidelity) == ("kinetic", "quasistatic") and res.neck_temperature_K is not None
    with pytest.raises(SintercalError, match="unknown fidelity"):
        simulate(scene, n=1, fidelity="implicit")
