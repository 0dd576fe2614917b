"""A short hash of source files, for keys that must change whenever the code behind a result does
(numba's kernel cache, the filter's resumable stores)."""

from __future__ import annotations

import hashlib
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def source_key(*paths: Path) -> str:
    """A 16-hex-digit hash of the ``*.py`` files under each of ``paths`` (folders, searched
    recursively, or single files): their names relative to the folder and their contents, in a
    sorted order, so that the key is the same on every machine and changes with any edit, also
    with a module added or removed."""
    digest = hashlib.sha256()
    for root in paths:
        root = Path(root)
        files = sorted(root.rglob("*.py")) if root.is_dir() else [root]
        for path in files:
            digest.update((path.relative_to(root).as_posix() if root.is_dir() else path.name).encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()[:16]


#: the code a filter's stored simulations and analyses come from: the engine, the scenes that map
#: its output to observables, the case model, the filter, and the problem built from a case
NUMERICS_SOURCES = tuple(PACKAGE_DIR / name for name in
                         ("engine", "scenes", "config", "calibration", "problem.py", "centring.py"))


def numerics_key() -> str:
    """:func:`source_key` of :data:`NUMERICS_SOURCES`."""
    return source_key(*NUMERICS_SOURCES)
