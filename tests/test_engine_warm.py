"""The numba warm-up: compiles what a run needs without reporting on models the run never uses."""

import logging

from sintercal.config import load_case
from sintercal.engine.warm import warm_groups, warm_kernels


def test_warm_up_of_an_auto_case_does_not_warn_about_the_forced_model(repo_root, caplog):
    path = repo_root / "config/cases/ps_e23.yaml"
    case = load_case(path)
    assert case.integration.fidelity == "auto"
    assert warm_groups([case]) == ["quasistatic", "dynamic", "optics"]
    with caplog.at_level(logging.INFO):
        done = warm_kernels([path], groups=["quasistatic", "dynamic"])
    assert len(done) == 2 and any("quasistatic" in d for d in done) and any("dynamic" in d for d in done)
    assert "forced quasi-static" not in caplog.text
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text


def test_kinetic_case_warms_its_own_kernel(repo_root):
    """A kinetic-law case needs (and compiles) the kinetic kernel, not the inertial pair's."""
    from sintercal.config import load_case
    from sintercal.engine.warm import warm_groups, warm_kernels

    path = repo_root / "config" / "cases" / "ps_e23_kinetic.yaml"
    assert warm_groups([load_case(path)]) == ["kinetic", "optics"]
    done = warm_kernels([path], groups=["kinetic"])
    assert len(done) == 1 and "kinetic" in done[0]


def test_warm_up_depends_on_the_laws_of_its_group_not_on_cases(repo_root):
    """The law is a runtime argument of the engine kernels: a group's warm-up serves every law in
    it, so the workflow keys the warm-up on the group's laws, never on a case list."""
    from sintercal.config import load_case
    from sintercal.engine.layout import LAWS
    from sintercal.engine.warm import GROUPS, engine_groups, group_laws

    assert group_laws("dynamic") == group_laws("quasistatic") == sorted(LAWS)
    assert group_laws("kinetic") == ["kinetic"] and group_laws("optics") == []
    for name in ("ps_e19", "ps_e19_kinetic", "pa12_isothermal"):
        case = load_case(repo_root / f"config/cases/{name}.yaml")
        for group in engine_groups(case):
            assert group in GROUPS and (case.contact.law in group_laws(group))


def test_kernel_cache_key_follows_every_engine_module(tmp_path):
    """numba reuses a cached kernel while its own file is unchanged, even if a function it inlines
    from another module changed: the cache directory's key must change with any engine module
    (the step loop's helpers in stepping.py, a module added later), not only with a chosen few."""
    import shutil

    from sintercal.engine import _numba_cache

    for path in _numba_cache.ENGINE_DIR.glob("*.py"):
        shutil.copy(path, tmp_path / path.name)
    key = _numba_cache.source_key(tmp_path)
    assert key == _numba_cache.source_key(_numba_cache.ENGINE_DIR)
    stepping = tmp_path / "stepping.py"
    stepping.write_text(stepping.read_text().replace("SHRINK_MIN = 0.2", "SHRINK_MIN = 0.25"))
    edited = _numba_cache.source_key(tmp_path)
    assert edited != key
    (tmp_path / "three_body.py").write_text("X = 1\n")
    assert _numba_cache.source_key(tmp_path) not in (key, edited)


def test_kernel_cache_is_keyed_under_the_users_folder_and_beside_an_unwritable_one(tmp_path, monkeypatch):
    """A user's NUMBA_CACHE_DIR chooses where the cache lives, not whether it is keyed: an edited
    engine module must not load kernels compiled from the old one there either; a folder that
    cannot be written gives way to the next place."""
    import numba

    from sintercal.engine import _numba_cache

    before = numba.config.CACHE_DIR
    try:
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
        got = _numba_cache.configure()
        assert got == tmp_path / "mine" / _numba_cache.source_key() and got.is_dir()
        assert numba.config.CACHE_DIR == str(got)
        blocker = tmp_path / "file"
        blocker.write_text("not a folder")
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "below"))  # cannot be created
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        got = _numba_cache.configure()
        assert got == tmp_path / "xdg" / "sintercal" / "numba" / _numba_cache.source_key()
    finally:
        numba.config.CACHE_DIR = before
