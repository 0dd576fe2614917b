"""Whole-file writes, shared by every layer (like :mod:`sintercal.errors`): a file another job or
a resumed run reads appears complete or not at all."""

from __future__ import annotations

import os
import uuid
from pathlib import Path


def write_atomically(path, write) -> Path:
    """Write ``path`` whole: ``write(tmp)`` into a new temporary file beside it (the same
    filesystem, a name of its own per call: ``.<name>.<pid>.<random>.tmp``), then renamed into
    place, so that a reader never sees half a file and two writers never share a temporary.

    A write that fails or is interrupted (an exception, a full disk, a kill signal raised as
    ``KeyboardInterrupt``) leaves no temporary behind and ``path`` as it was.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is created.
    write : callable
        ``write(tmp: Path)``: creates and fills ``tmp``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
