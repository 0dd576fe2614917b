"""The store key covers everything a case's results depend on; the console's progress lines."""

import io
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from sintercal.config import load_case
from sintercal.pipeline import ConsoleProgress, open_store, physics_metadata, run_key, _problem

FILTER = {"n_samples": 8, "posterior_ess": 12}


def _key(case_path, absorption=None, mode="mean", filter_cfg=FILTER):
    case, space, obs, settings = _problem(case_path, filter_cfg)
    return run_key(space, obs, settings, 7, physics_metadata(case, absorption, mode))


def _project(repo_root, dst):
    """A copy of the case, material and data files (edited by the tests, not the checkout's)."""
    for name in ("config", "data"):
        shutil.copytree(repo_root / name, dst / name)
    return dst / "config/cases/ps_e19.yaml"


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new))


def _table(path, scale=1.0):
    r = np.linspace(0.0, 1.0, 11)
    with h5py.File(path, "w") as f:
        g = f.create_group("table")
        g["overlap_ratio"], g["e_abs_particle1"], g["e_abs_particle2"] = r, 0.3 * scale + 0 * r, 0.2 + 0 * r
    return path


def test_key_changes_with_every_physics_input(repo_root, tmp_path):
    case = _project(repo_root, tmp_path / "a")
    table = _table(tmp_path / "fit.h5")
    base = _key(case, table)
    assert _key(case, table) == base  # deterministic
    assert _key(case, table, mode="max") != base  # temperature_observable
    assert _key(case, _table(tmp_path / "fit2.h5", scale=2.0)) != base  # another absorption table
    assert _key(case, table, filter_cfg={**FILTER, "n_samples": 9}) != base  # filter settings
    keys = {base}
    for file, old, new in [
            (case, "energy_J: 19.0e-6", "energy_J: 38.0e-6"),  # the scene
            (case, "restitution: 0.15", "restitution: 0.2"),  # a fixed value
            (case, "law: mercurydpm_stable", "law: mercurydpm"),  # the contact law
            (case.parents[1] / "materials/ps.yaml", "heat_capacity_J_kgK: 1320",
             "heat_capacity_J_kgK: 2640")]:  # the material file
        _edit(file, old, new)
        keys.add(_key(case, table))
    assert len(keys) == 5, "an edit left the key unchanged"


def test_key_ignores_where_the_project_lies_and_its_comments(repo_root, tmp_path):
    first = _project(repo_root, tmp_path / "a")
    moved = _project(repo_root, tmp_path / "elsewhere/b")
    _edit(moved, "description: PS particle pair", "description: A PS particle pair")
    _edit(moved, "# PS pair, E_in = 19 uJ", "# edited comment, PS pair, E_in = 19 uJ")
    assert load_case(first).source_dir != load_case(moved).source_dir
    assert _key(first) == _key(moved)


def test_traced_table_counts_only_for_cases_that_use_it(repo_root, tmp_path):
    """PA12 at 192 uJ takes the traced table, the isothermal PA12 case has no laser."""
    one, two = _table(tmp_path / "one.h5"), _table(tmp_path / "two.h5", scale=2.0)
    laser = repo_root / "config/cases/pa12_e192.yaml"
    iso = repo_root / "config/cases/pa12_isothermal.yaml"
    assert physics_metadata(load_case(laser), one, "mean")["absorption_table"] is not None
    assert _key(laser, one) != _key(laser, two)
    assert physics_metadata(load_case(iso), one, "mean")["absorption_table"] is None
    assert _key(iso, one) == _key(iso, two)


def test_new_store_says_why_the_old_one_is_not_used(repo_root, tmp_path, caplog):
    case_path = _project(repo_root, tmp_path / "a")
    root = tmp_path / "results/ps_e19/store"

    def opened():
        case, space, obs, settings = _problem(case_path, FILTER)
        return open_store(root, space, obs, settings, 7, physics_metadata(case, None, "mean"))

    old = opened()
    assert old.exists() and old.path.parent == root
    assert opened().path == old.path  # same physics: the same store, resumed
    _edit(case_path, "energy_J: 19.0e-6", "energy_J: 38.0e-6")
    with caplog.at_level("INFO", logger="sintercal.pipeline"):
        new = opened()
    assert new.path != old.path and old.exists() and new.exists()
    (line,) = [r.getMessage() for r in caplog.records if "new store" in r.getMessage()]
    assert old.path.name in line and "physics.case.scene.laser.energy_J" in line, line


class _Settings:
    likelihood, posterior_ess = "bayesian", 12.0


class _Record:
    def __init__(self, iteration, beta, pooled, converged=False):
        self.iteration, self.beta, self.ess, self.ess_pooled = iteration, beta, 0.3, pooled
        self.converged, self.sigma = converged, float("nan")


LINE = re.compile(r"^ps_e19 iteration \d+ of at most 8: beta [0-9.e+-]+, ESS [0-9.]+, pooled ESS "
                  r"\d+/12; [0-9.]+ s, [0-9.]+ s so far; (ETA ~\d+ s \(~\d+ more iterations?\)|"
                  r"converged|stopped: iterations cap reached)$")


def test_progress_lines_are_rate_limited_and_always_show_the_last(monkeypatch):
    now = [0.0]
    out = io.StringIO()
    progress = ConsoleProgress("ps_e19", _Settings(), 8, stream=out, min_interval_s=2.0,
                               clock=lambda: now[0])
    history = [(0.01, 1), (0.05, 1), (0.2, 2), (1.0, 4), (1.0, 7), (1.0, 12, True)]
    written = []
    for i, (beta, pooled, *done) in enumerate(history):
        now[0] += 0.5 if i < 4 else 3.0  # four fast iterations, then slow ones
        written.append(progress(_Record(i, beta, pooled, bool(done)), 0.5) is not None)
    lines = out.getvalue().splitlines()
    assert written == [True, False, False, False, True, True]  # first, then >= 2 s apart, last
    assert len(lines) == 3 and all(LINE.match(line) for line in lines), lines
    assert lines[-1].endswith("; converged")
    # beta = 1 and the pooled ESS rising by 3 per iteration: 5 more to reach 12 from 4 ... 7
    assert "(~2 more iterations)" in lines[1]


def test_progress_estimate_never_exceeds_the_cap():
    progress = ConsoleProgress("ps_e19", _Settings(), 8, stream=io.StringIO(), min_interval_s=0)
    assert progress.remaining(_Record(0, 1e-6, 1)) <= 7
    assert progress.remaining(_Record(6, 1.0, 1)) == 1


def test_progress_of_a_run_whose_beta_stays_at_zero():
    """A pooled case's first iterations stay at beta = 0 (the prior): the line still prints,
    with the cap as the estimate, and the rise is measured from the first positive beta."""
    out = io.StringIO()
    progress = ConsoleProgress("ps_e19", _Settings(), 8, stream=out, min_interval_s=0)
    for i, beta in enumerate((0.0, 0.0, 0.01)):
        assert progress(_Record(i, beta, 1), 0.5) is not None
    assert progress.remaining(_Record(1, 0.0, 1)) == 6
    assert all(LINE.match(line) for line in out.getvalue().splitlines())


def test_key_changes_with_the_numerics_code_and_not_with_the_plots(repo_root, tmp_path, monkeypatch):
    """A store simulated or analysed by other engine, scene, case-model or filter code is not
    resumed (a rerun after a library edit or an upgrade recomputes); an edit of the report code
    keeps it. Checked on a copy of the package's sources."""
    from sintercal import sources

    copy = tmp_path / "sintercal"
    shutil.copytree(sources.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(sources, "NUMERICS_SOURCES",
                        tuple(copy / p.relative_to(sources.PACKAGE_DIR) for p in sources.NUMERICS_SOURCES))
    case = repo_root / "config/cases/ps_e19.yaml"
    base = _key(case)
    assert physics_metadata(load_case(case), None, "mean")["numerics_code"] == sources.numerics_key()
    _edit(copy / "report/plots.py", "import", "import  ")  # plots: the same store
    assert _key(case) == base
    keys = {base}
    for file, old, new in [("engine/heat.py", "import", "import  "),
                           ("calibration/likelihood.py", "import", "import  "),
                           ("scenes/pair.py", "import", "import  "),
                           ("problem.py", "import", "import  ")]:
        _edit(copy / file, old, new)
        keys.add(_key(case))
    assert len(keys) == 5, "an edit of the numerics code left the key unchanged"
    (copy / "engine/three_body.py").write_text("X = 1\n")  # a module added
    assert _key(case) not in keys
