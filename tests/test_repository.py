"""The repository explains itself: no tracked file points at a reference folder that users' clones lack.

The project's design notes, the paper and the reference data lived in a folder beside the checkout;
a user's clone has none of it, so what users need is in ``docs/``. Only ``tests/data`` may name
that folder (it records where its reference files were copied from).
"""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: the reference folder's name and its subfolders, joined here so that this file does not match
FOLDER = "shared"
PATTERN = re.compile(r"(\.\./)?" + FOLDER + r"/(docs|paper|reference|experimental)")
ALLOWED_PREFIX = "tests/data/"


def _tracked_files() -> list[str]:
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=REPO, capture_output=True,
                             text=True, check=True).stdout.strip()
    except subprocess.CalledProcessError:
        pytest.skip("not a git checkout")
    if Path(top).resolve() != REPO:
        pytest.skip(f"{REPO} is not the top of a git checkout")
    out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    return [name for name in out.decode("utf-8", "surrogateescape").split("\0") if name]


def offending_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line that names the reference folder."""
    return [(i, line.strip()) for i, line in enumerate(text.splitlines(), 1) if PATTERN.search(line)]


def test_pattern_catches_every_form_of_the_pointer():
    for pointer in ("../" + FOLDER + "/docs/model.md", FOLDER + "/docs/calibration.md section 4",
                    "`" + FOLDER + "/paper/`", "see ../../" + FOLDER + "/experimental/README.md",
                    FOLDER + "/reference/raytracer/absorption_reference.csv"):
        assert offending_lines("x\n" + pointer) == [(2, pointer)], pointer
    for harmless in ("the shared ray trace", "shared by all five energies", "a shared filesystem",
                     "docs/model.md section 2", "tests/data/raytracer/"):
        assert offending_lines(harmless) == [], harmless


def test_no_tracked_file_outside_tests_data_names_the_reference_folder():
    files = _tracked_files()
    assert "README.md" in files and "docs/model.md" in files  # the listing is the real checkout
    hits = []
    for name in files:
        if name.startswith(ALLOWED_PREFIX):
            continue
        path = REPO / name
        if not path.is_file():  # deleted in the working tree but still in the index
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:  # binary (figures): no text pointers to check
            continue
        for lineno, line in offending_lines(data.decode("utf-8", "replace")):
            hits.append(f"{name}:{lineno}: {line}")
    assert not hits, ("these tracked files point at a folder users' clones do not have; put what users "
                      "need into docs/ and link there:\n" + "\n".join(hits))


def test_every_model_parameter_is_in_the_registry_table(repo_root):
    """docs/model.md's parameter registry names every parameter a case can fix or calibrate."""
    from sintercal.config.parameters import MODEL_PARAMETERS

    text = (repo_root / "docs/model.md").read_text()
    table = text[text.index("| name | symbol | unit | default |"):]
    missing = [name for name in MODEL_PARAMETERS if f"`{name}`" not in table]
    assert not missing, missing
