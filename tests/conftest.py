"""Shared pytest set-up: single-threaded BLAS (2-core machine; oversubscription is ~10x slower)."""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"

#: the engine's kernel groups (sintercal.engine.warm.GROUPS) in two sets of about equal compile time
WARM_SETS = (("quasistatic", "dynamic"), ("kinetic", "optics"))


def pytest_sessionstart(session):
    """Under CI (a fresh clone, numba's cache empty) compile the engine's kernels in two processes
    at once before the first test, as the workflow's warm_numba jobs do: compiled one after the
    other inside the tests that first need them, they take about twice as long. A failure here
    is reported and left to the tests, which compile what they need themselves."""
    if os.environ.get("CI", "").lower() not in ("1", "true", "yes"):
        return
    import subprocess
    import sys

    code = ("import sys; from sintercal.engine.warm import warm_kernels; "
            "warm_kernels(sorted(sys.argv[2:]), groups=sys.argv[1].split(','))")
    cases = [str(p) for p in (REPO / "config/cases").glob("*.yaml")]
    jobs = [subprocess.Popen([sys.executable, "-c", code, ",".join(groups), *cases], cwd=REPO,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for groups in WARM_SETS]
    for groups, job in zip(WARM_SETS, jobs):
        try:
            _, err = job.communicate(timeout=900)
        except subprocess.TimeoutExpired:  # never a hung session: the tests compile what they need
            job.kill()
            _, err = job.communicate()
        if job.returncode != 0:
            print(f"warming the {', '.join(groups)} kernels failed:\n{err[-2000:]}", file=sys.stderr)


@pytest.fixture(scope="session", autouse=True)
def _absorption_cache(tmp_path_factory):
    """A fresh absorption cache per test session: tests never read or fill the user's cache."""
    os.environ["SINTERCAL_CACHE"] = str(tmp_path_factory.mktemp("sintercal-cache"))
    yield


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA
