"""Point numba's on-disk cache at a directory keyed by a hash of the engine's sources.

numba's ``cache=True`` invalidates a cached function only when *its own* file changes, not when a
kernel it calls (or inlines, or reads a constant from) in another module does, so a stale cache
could silently run old physics. Keying the directory by the hash of every module of the engine
package removes that trap, also for a kernel module added later; it also gives each installed
version its own cache. An explicit ``NUMBA_CACHE_DIR`` set by the user always wins.
"""

import hashlib
import os
from pathlib import Path

import numba

ENGINE_DIR = Path(__file__).resolve().parent


def source_key(directory: Path = ENGINE_DIR) -> str:
    """A 16-hex-digit hash of every ``*.py`` file in ``directory`` (names and contents, sorted)."""
    digest = hashlib.sha256()
    for path in sorted(Path(directory).glob("*.py")):
        digest.update(path.name.encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def configure() -> Path | None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "sintercal" / "numba"
    cache_dir = base / source_key()
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # read-only home: fall back to numba's default (next to the sources)
    numba.config.CACHE_DIR = str(cache_dir)
    return cache_dir
