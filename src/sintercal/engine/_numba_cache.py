"""Point numba's on-disk cache at a directory keyed by a hash of the engine's sources.

numba's ``cache=True`` invalidates a cached function only when *its own* file changes, not when a
kernel it calls (or inlines, or reads a constant from) in another module does, so a stale cache
could silently run old physics. Keying the directory by the hash of every module of the engine
package removes that trap, also for a kernel module added later; it also gives each installed
version its own cache. The key is a subdirectory of the user's ``NUMBA_CACHE_DIR`` where one is
set (the location is the user's; the key is still needed), of ``~/.cache/sintercal/numba``
otherwise, and of the temporary directory where neither can be written.
"""

import os
import tempfile
from pathlib import Path

import numba

from ..sources import source_key as _source_key

ENGINE_DIR = Path(__file__).resolve().parent


def source_key(directory: Path = ENGINE_DIR) -> str:
    """:func:`sintercal.sources.source_key` of the engine package (or of ``directory``)."""
    return _source_key(directory)


def configure() -> Path | None:
    """Set numba's cache directory to a keyed one; returns it (None: none could be created, and
    numba keeps its own default)."""
    key = source_key()
    bases = [Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else []
    bases += [Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "sintercal" / "numba",
              Path(tempfile.gettempdir()) / f"sintercal-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}"]
    for base in bases:
        cache_dir = base / key
        try:
            cache_dir.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue  # read-only: the next place
        numba.config.CACHE_DIR = str(cache_dir)
        return cache_dir
    return None
